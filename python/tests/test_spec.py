"""The spec language from Python: parsing, errors with spans, evaluation, batches, tokens."""

import pickle

import numpy as np
import pytest

from morl_logic import Spec, SpecError

# The README's example: what `experiments spec check "o1 & & o2"` prints (exit 2).
README_ERROR = """\
Error: missing specification between `&` and `&`
   ,-[ spec:1:4 ]
   |
 1 | o1 & & o2
   |    ^|^  
   |     `--- two operators in a row
   | 
   | Help: remove one operator or put a specification between them
---'
"""


def reference(text_tree, r):
    """A pure-Python evaluator of the semantics, on a tree from `parse_ref`."""
    kind = text_tree[0]
    if kind == "obj":
        return r[text_tree[1] - 1]
    if kind == "not":
        return 1.0 - r[text_tree[1] - 1]
    if kind == "ge":
        return 1.0 if r[text_tree[1] - 1] >= text_tree[2] else 0.0
    if kind == "le":
        return 1.0 if r[text_tree[1] - 1] <= text_tree[2] else 0.0
    if kind == "and":
        return min(reference(text_tree[1], r), reference(text_tree[2], r))
    return max(reference(text_tree[1], r), reference(text_tree[2], r))


def test_parse_canonical_and_aliases():
    s = Spec("o2 ≥ 1.0 and (o1 or ¬o3)")
    assert str(s) == "o2 >= 1 & (o1 | !o3)"
    assert s.text == "o2 ≥ 1.0 and (o1 or ¬o3)"
    assert s.max_objective == 3
    assert s.objectives is None
    assert s == Spec("o2 >= 1 & (o1 | -o3)")
    assert hash(s) == hash(Spec("o2>=1&(o1|!o3)"))
    assert s != Spec("o1")
    assert repr(Spec("o1", objectives=2)) == "Spec(\"o1\", objectives=2)"
    assert pickle.loads(pickle.dumps(s)) == s


def test_eval_matches_the_readme():
    assert Spec("o2 ≥ 1.0 and (o1 or ¬o3)").eval([0.2, 1.0, 0.25]) == 0.75
    assert Spec("o1 >= .8 & o3 <= .6").eval([0.9, 0.2, 0.5]) == 1.0
    assert Spec("o1 >= .8 & o3 <= .6").eval(np.array([0.7, 0.2, 0.5])) == 0.0


def test_error_is_the_cli_caret_diagnostic():
    with pytest.raises(SpecError) as e:
        Spec("o1 & & o2")
    assert str(e.value) == README_ERROR
    assert e.value.span == (3, 6)  # `& &`
    assert e.value.source == "o1 & & o2"
    assert isinstance(e.value, ValueError)


def test_error_matches_the_cli(cli):
    for text in ["o1 & & o2", "o1 & (o2", "o0 | o7 >= 2", "o1 $ o2"]:
        proc = cli("spec", "check", text, check=False)
        assert proc.returncode == 2, proc.stderr
        with pytest.raises(SpecError) as e:
            Spec(text)
        assert str(e.value) == proc.stderr


def test_error_spans_are_byte_offsets():
    with pytest.raises(SpecError) as e:
        Spec("¬o1 ∧ o9", objectives=3)
    start, end = e.value.span
    assert "¬o1 ∧ o9".encode()[start:end] == b"o9"
    assert "o9" in str(e.value)
    with pytest.raises(SpecError) as e:
        Spec("o0 | o1 >= 1.5")
    assert len(e.value.spans) == 2
    assert len(e.value.messages) == 2
    for text in ["", "o1 &", "(o1", "o1 o2", "o1 >= "]:
        with pytest.raises(SpecError) as e:
            Spec(text)
        assert e.value.span is not None


def test_objectives_bound_the_spec():
    Spec("o3", objectives=3)
    with pytest.raises(SpecError):
        Spec("o4", objectives=3)


def test_eval_checks_its_input():
    s = Spec("o1 & o3")
    with pytest.raises(ValueError, match="reads o3"):
        s.eval([0.5, 0.5])
    with pytest.raises(ValueError, match=r"component 2 is 1\.5"):
        s.eval([0.5, 1.5, 0.5])
    with pytest.raises(ValueError, match="parsed for 3 objectives"):
        Spec("o1", objectives=3).eval([0.5, 0.5])
    with pytest.raises(ValueError, match="row 1, component 1"):
        s.eval_batch(np.array([[0.1, 0.2, 0.3], [float("nan"), 0.2, 0.3]]))
    with pytest.raises(ValueError, match=r"shape \(n, k\)"):
        s.eval_batch(np.zeros(3))


TREES = {
    "o1 & o2 | !o3": ("or", ("and", ("obj", 1), ("obj", 2)), ("not", 3)),
    "o2 >= .5 & (o1 | o3 <= .2)": ("and", ("ge", 2, 0.5), ("or", ("obj", 1), ("le", 3, 0.2))),
    "!o1 | !o2 & o4 >= 1": ("or", ("not", 1), ("and", ("not", 2), ("ge", 4, 1.0))),
}


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_eval_batch_equals_the_rust_evaluator(dtype):
    rng = np.random.default_rng(0)
    for text, tree in TREES.items():
        spec = Spec(text)
        for n in [1, 7, 64, 1000]:
            a = rng.random((n, 4)).astype(dtype)
            a[rng.random((n, 4)) < 0.1] = 0.5  # exact ties with the thresholds
            got = spec.eval_batch(a)
            assert got.shape == (n,) and got.dtype == np.float32
            one = np.array([spec.eval(row) for row in a.astype(np.float32)], dtype=np.float32)
            np.testing.assert_array_equal(got, one)
            ref = np.array([reference(tree, row) for row in a.astype(np.float32)], dtype=np.float32)
            np.testing.assert_array_equal(got, ref)
    # Non-contiguous and list input, and an empty batch.
    a = rng.random((50, 8)).astype(np.float32)[:, ::2]
    np.testing.assert_array_equal(Spec("o1 | o4").eval_batch(a), np.maximum(a[:, 0], a[:, 3]))
    assert Spec("o1").eval_batch([[0.25], [0.5]]).tolist() == [0.25, 0.5]
    assert Spec("o1").eval_batch(np.zeros((0, 1))).shape == (0,)


def test_tokens_as_the_cli_prints_them(cli):
    import json

    s = Spec("o2 >= 1 & ((o1 | -o3))")
    out = json.loads(cli("spec", "check", "o2 >= 1 & ((o1 | -o3))", "--json").stdout)
    assert s.tokens == out["tokens"]
    assert s.tokens[:3] == ["o2", ">=", "1"]
    assert Spec("o1 >= .55").tokens == ["o1", ">=", ".55"]
    with pytest.raises(SpecError, match="not in the vocabulary"):
        Spec("o7").tokens


def test_type_errors():
    with pytest.raises(TypeError):
        Spec(3)
