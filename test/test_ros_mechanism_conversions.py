"""Designs of any mechanism in ROS messages, without a ROS context (conversions.mechanisms).

The five-bar's Design messages (xi, names, mechanism) and their refusals; the pallet
loader's messages carrying xi beside their named fields; a bad mechanism file in one line.
"""

import numpy as np
import pytest

from manip_design.errors import MechanismFileError, ParameterError
from manip_design.mechanisms.registry import load_mechanism
from manip_design.model.params import Design, DESIGN_NAMES
from manip_design.msg import Design as DesignMsg
from manip_design.ros import conversions

FIVE_BAR = load_mechanism('five-bar')
NOMINAL = np.array(FIVE_BAR.spec.nominal)


def xi_design(xi, mechanism='five-bar', names=None):
    return DesignMsg(mechanism=mechanism, xi=[float(v) for v in xi],
                     names=list(names) if names is not None else [])


def test_a_five_bar_design_message_round_trips():
    msg = conversions.mechanism_design_msg(FIVE_BAR, NOMINAL)
    assert msg.mechanism == 'five-bar'
    assert list(msg.names) == list(FIVE_BAR.spec.parameter_names)
    assert list(msg.xi) == NOMINAL.tolist()
    # The pallet loader's named fields stay at their defaults.
    assert (msg.l1, msg.l2, msg.l3, msg.l, msg.alpha) == (0.6, 0.5, 0.2, 0.15, 0.0)
    np.testing.assert_array_equal(conversions.generic_xi_from_msg(msg, FIVE_BAR), NOMINAL)
    msg.mechanism, msg.names = '', []
    np.testing.assert_array_equal(conversions.generic_xi_from_msg(msg, FIVE_BAR), NOMINAL)


@pytest.mark.parametrize('msg, text', [
    (xi_design(NOMINAL, mechanism='pallet-loader'), 'this node serves five-bar'),
    (xi_design(NOMINAL[::-1], names=FIVE_BAR.spec.parameter_names[::-1]), 'in their order'),
    (xi_design(NOMINAL[:4]), 'takes 5 values'),
    (xi_design([0.5, 0.7, 0.5, 0.7, -0.2]), 'd must lie in'),
    (DesignMsg(), 'xi is empty'),
])
def test_five_bar_designs_that_are_refused(msg, text):
    with pytest.raises(ParameterError, match=text):
        conversions.generic_xi_from_msg(msg, FIVE_BAR)


def test_the_pallet_loaders_messages_carry_xi_and_the_named_fields():
    msg = conversions.design_to_msg(Design(L1=0.62, alpha=-0.1))
    assert msg.mechanism == 'pallet-loader' and list(msg.names) == list(DESIGN_NAMES)
    assert list(msg.xi) == [0.62, 0.5, 0.2, 0.15, -0.1] and (msg.l1, msg.alpha) == (0.62, -0.1)
    assert conversions.design_from_msg(msg) == Design(L1=0.62, alpha=-0.1)
    # The named fields alone, as before; xi alone, with the ROS names or none.
    assert conversions.design_from_msg(DesignMsg(l1=0.62)) == Design(L1=0.62)
    xi_only = DesignMsg(xi=[0.62, 0.5, 0.2, 0.15, 0.0], names=['l1', 'l2', 'l3', 'l', 'alpha'])
    assert conversions.design_from_msg(xi_only) == Design(L1=0.62)
    with pytest.raises(ParameterError, match='this node serves pallet-loader'):
        conversions.design_from_msg(DesignMsg(mechanism='five-bar'))
    with pytest.raises(ParameterError, match='design.xi L3'):
        conversions.design_from_msg(DesignMsg(xi=[0.6, 0.5, -0.2, 0.15, 0.0]))


def test_a_bad_mechanism_file_is_one_line_naming_the_field(tmp_path):
    text = (FIVE_BAR.spec.source and open(FIVE_BAR.spec.source).read()).replace(
        'end_effector: {joint: t1', 'end_effector: {joint: t9')
    path = tmp_path / 'broken.yaml'
    path.write_text(text)
    with pytest.raises(MechanismFileError) as caught:
        conversions.load_served(str(path))
    message = str(caught.value)
    assert '\n' not in message and 'end_effector' in message and 'broken.yaml' in message
    with pytest.raises(MechanismFileError, match='unknown mechanism'):
        conversions.load_served('six-bar')
    with pytest.raises(ParameterError, match='no registered closed forms'):
        conversions.load_served('five-bar', 'closed-form')
