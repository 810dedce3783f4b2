"""The ``ray`` executor's parameters: ``executor = {type = "ray", address = "auto" | "ray://host:port", ...}``."""

from __future__ import annotations

import re

from pydantic import Field, field_validator

from prefgrasp_core.config import StrictModel

__all__ = ["RayExecutorConfig"]

_CLIENT_ADDRESS = re.compile(r"^ray://(?P<host>[^\s:/]+|\[[0-9A-Fa-f:.]+\]):(?P<port>\d{1,5})$")


class RayExecutorConfig(StrictModel):
    """Where the trials run: a local cluster started for the run (no address), or an existing cluster."""

    address: str | None = Field(
        None,
        description='"auto": the cluster that `ray start` runs on this machine (a head node, or a worker node '
        "joined to one); \"ray://host:port\": a cluster's Ray Client server (the head's port 10001 by default); "
        "unset: a local cluster started for the run and stopped after it (token authentication, no dashboard)",
    )
    num_cpus: int | None = Field(
        None, ge=1, description="CPUs of the local cluster started when no address is set (default: this machine's)"
    )
    object_store_mb: int = Field(
        128,
        ge=80,
        description="object store of the local cluster started when no address is set, in MiB (trial jobs and "
        "their summaries are small; Ray's minimum is about 75 MiB)",
    )
    max_retries: int = Field(
        2,
        ge=0,
        description="times a trial is started again after its worker process or node died; an exception raised "
        "by the trial itself is not retried (a seeded trial fails the same way again) but reported with its trial",
    )
    connect_timeout_s: float = Field(
        10.0, gt=0, le=600, description="seconds to wait for the cluster at `address` before giving up"
    )

    @field_validator("address")
    @classmethod
    def _address(cls, v: str | None) -> str | None:
        if v is None or v == "auto":
            return v
        match = _CLIENT_ADDRESS.match(v)
        if match is None or not 0 < int(match["port"]) < 65536:
            raise ValueError(
                f'{v!r} is not a Ray address: use "auto" (the cluster running on this machine), '
                '"ray://host:port" (a cluster\'s Ray Client server), or leave it unset for a local cluster'
            )
        return v

    def client_host_port(self) -> tuple[str, int] | None:
        """(host, port) of a ``ray://`` address (None otherwise)."""
        match = _CLIENT_ADDRESS.match(self.address or "")
        return (match["host"].strip("[]"), int(match["port"])) if match else None
