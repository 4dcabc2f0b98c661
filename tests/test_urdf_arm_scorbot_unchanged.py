"""The SCORBOT, now one arm of the generic chain, gives the numbers it gave before (DH path at 4283d52).

``tests/data/scorbot_reference.npz`` was written by ``tests/data/scorbot_reference.py`` on the revision
before the change. The CasADi graph is the same, so every number must be equal to the last bit (any
mis-converted DH number, a length off by 1e-12 m, changes some of them).
"""

from pathlib import Path

import numpy as np
import pytest

from omniwmr_opt.urdf import robot_urdf

from .data.scorbot_reference import inputs, reference

REF = Path(__file__).parent / "data" / "scorbot_reference.npz"


@pytest.fixture(scope="module")
def stored():
    return dict(np.load(REF))


@pytest.fixture(scope="module")
def now():
    model, q, qd, qdd, mount = inputs()
    return reference(model, q, qd, qdd, mount)


def test_inputs_are_the_stored_ones(stored):
    _, q, qd, qdd, mount = inputs()
    for name, value in dict(q=q, qd=qd, qdd=qdd, mount=mount).items():
        np.testing.assert_array_equal(value, stored[name])


def test_every_output_unchanged(stored, now):
    names = set(stored) - {"q", "qd", "qdd", "mount", "urdf"}
    assert names == set(now)
    for name in sorted(names):
        # the compiled kernel's stored numbers had fused multiply-adds (they stay in the file, from the
        # revision before the change, unread); it now gives the VM's to the bit
        # (docs/decisions/0032-evaluation-compiled-when-it-pays.md), so it must equal the stored VM numbers
        expected = stored[name.replace("coupled_jit.", "coupled.")]
        np.testing.assert_array_equal(now[name], expected, err_msg=name)


def test_exported_urdf_unchanged(stored):
    model, *_ = inputs()
    assert robot_urdf(model) == str(stored["urdf"])
