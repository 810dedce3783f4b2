"""The templates of one grasp type: the base contact database's (seeded from the demonstrations, loaded or given)
and those learned from successful rollouts (thesis Fig. 3.1: "finger contact information are extracted and stored
in database C^k" after every successful grasp, Fig. 3.2a).

Cost bound (our choice; the thesis lets C^k grow without limit, and every template costs one ICP run per patch):

* at most ``max_templates`` templates: the base database's (all of them, or its first ``max_templates``), then the
  most recent learned ones in the room left; older learned templates are dropped;
* learned contacts are buffered and the templates refreshed once per ``update_every`` successful rollouts of the
  type. Each refresh that changes the templates increments :attr:`TemplateLibrary.version`, which keys the
  candidate pools (:mod:`.pool`), so pools are rebuilt at most once per batch.

A success whose contacts make no template (thumb or index did not touch, too few part points) counts towards the
batch but adds nothing. Everything is a function of the sequence of added rollouts: same sequence, same templates.
"""

from __future__ import annotations

from prefgrasp_scene.contact_db import ContactDatabase, ContactEntry

from .templates import Template, template_from_entry, templates_from_database

__all__ = ["TemplateLibrary"]


class TemplateLibrary:
    """Templates of ``grasp_type``; ``base`` may be None (then only learned templates, with a default database's
    cloud parameters and ``seed``). ``max_templates`` None: no cap."""

    def __init__(
        self,
        grasp_type: str,
        base: ContactDatabase | None,
        *,
        max_templates: int | None = None,
        update_every: int = 12,
        seed: int = 0,
    ):
        if update_every < 1:
            raise ValueError(f"update_every must be >= 1, got {update_every}")
        self.grasp_type = grasp_type
        self.base = base
        params = dict(radius=base.radius, density=base.density, seed=base.seed) if base is not None else dict(seed=seed)
        # cut contact parts with the base database's parameters, so they come from the same object clouds
        self._cutter = ContactDatabase(grasp_type, **params)
        self.learned = ContactDatabase(grasp_type, **params)
        base_templates = templates_from_database(base) if base is not None else []
        self._base = base_templates[:max_templates] if max_templates is not None else base_templates
        self._room = None if max_templates is None else max_templates - len(self._base)
        self.update_every = int(update_every)
        self._learned: list[tuple[ContactEntry, Template]] = []
        self._pending: list[tuple[ContactEntry, Template | None]] = []
        self.version = 0
        self.n_added = 0

    @property
    def templates(self) -> list[Template]:
        """The templates in use: base first, then learned ones (oldest first)."""
        return self._base + [t for _, t in self._learned]

    @property
    def pending(self) -> int:
        """Successful rollouts buffered since the last refresh."""
        return len(self._pending)

    def add_rollout(self, rollout, object_spec) -> bool:
        """Buffer a successful rollout of this type (:meth:`ContactDatabase.add_from_rollout` checks it); refresh
        the templates when the batch is full. Returns True if the templates changed."""
        entry = self._cutter.add_from_rollout(rollout, object_spec)
        self._cutter.entries.clear()  # the cutter only computes contact parts; the batch holds them
        if entry is None:
            return False
        self.n_added += 1
        self._pending.append((entry, template_from_entry(entry)))
        if len(self._pending) < self.update_every:
            return False
        return self.refresh()

    def refresh(self) -> bool:
        """Apply the buffered contacts now (the batch need not be full). Returns True if the templates changed."""
        new = [(e, t) for e, t in self._pending if t is not None]
        self._pending = []
        if not new or self._room == 0:
            return False
        kept = self._learned + new
        if self._room is not None:
            kept = kept[-self._room :]
        self._learned = kept
        self.learned.entries = [e for e, _ in kept]
        self.version += 1
        return True
