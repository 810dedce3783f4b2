"""An in-process plugin for the undo tests: a synthetic oracle that withdraws its answers to chosen questions.

After answering question ``q`` in ``WITHDRAW`` it reports ``q`` as withdrawn (as the web oracle does when a person
presses undo) and answers the question that asks the same rollouts again with ``"skip"``, so the re-ask is visible.
"""

from prefgrasp_core import hookimpl
from prefgrasp_core.components.oracles import SyntheticOracle

WITHDRAW = (3, 9)


class WithdrawingOracle(SyntheticOracle):
    def __init__(self, *args, **kw):
        super().__init__(*args, **kw)
        self._withdrawn: list[int] = []
        self.asked: list = []

    def _ask(self, query):
        self.asked.append(query)
        if query.reask_of is not None:
            return "skip"
        answer = super()._ask(query)
        if query.id in WITHDRAW:
            self._withdrawn.append(query.id)
        return answer

    def retractions(self):
        out, self._withdrawn = self._withdrawn, []
        return out


@hookimpl
def prefgrasp_register_oracles(register):
    register(
        "withdrawing",
        "withdrawing_oracle:WithdrawingOracle",
        config="prefgrasp_core.components.oracles:SyntheticOracleConfig",
    )
