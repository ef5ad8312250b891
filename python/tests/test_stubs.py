"""The type stubs (_core.pyi) describe the extension as it is: every stubbed class and member exists."""

import ast
from pathlib import Path

import morl_logic
from morl_logic import _core

STUB = Path(morl_logic.__file__).with_name("_core.pyi")


def test_stub_ships_with_the_package():
    assert STUB.is_file()
    assert STUB.with_name("py.typed").is_file()


def test_every_stubbed_member_exists():
    tree = ast.parse(STUB.read_text())
    classes = [n for n in tree.body if isinstance(n, ast.ClassDef)]
    assert {c.name for c in classes} == {"Spec", "SpecError", "World", "Agent"}
    for c in classes:
        runtime = getattr(_core, c.name)
        for member in c.body:
            if isinstance(member, ast.FunctionDef):
                assert hasattr(runtime, member.name), f"{c.name}.{member.name}"
        public = {m for m in dir(runtime) if not m.startswith("_")}
        stubbed = {m.name for m in c.body if isinstance(m, ast.FunctionDef)}
        stubbed |= {m.target.id for m in c.body if isinstance(m, ast.AnnAssign)}
        if c.name != "SpecError":
            assert public <= stubbed, f"{c.name}: not in the stub: {sorted(public - stubbed)}"


def test_docstrings_read_well():
    for obj in [_core.Spec, _core.Spec.eval_batch, _core.World, _core.Agent, _core.Agent.score,
                morl_logic.SpecReward, morl_logic.MorlLogicEnv]:
        assert obj.__doc__ and len(obj.__doc__) > 40, obj
