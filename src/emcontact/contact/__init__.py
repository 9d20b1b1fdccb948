r"""Contact kernels for 2D frictionless contact: broad phase, NTS and segment-to-segment mortar.

Every constraint is a function of quadratic SE(2) invariants of the nodes of one contact pair,
and its force in the momentum balance is a discrete gradient that is directional
(:math:`\bar G\cdot\Delta q = \Delta\Phi`) and free of net force and torque about the
midpoint configuration.

Modules:

* :mod:`~emcontact.contact.search`: bounding-box broad phase.
* :mod:`~emcontact.contact.pairs`: local node lists, coordinate gathering, nodal sums.
* :mod:`~emcontact.contact.nts`, :mod:`~emcontact.contact.nts_selection`: node-to-segment.
* :mod:`~emcontact.contact.invariants_2d`, :mod:`~emcontact.contact.mortar_segments_2d`,
  :mod:`~emcontact.contact.mortar_gap_2d`, :mod:`~emcontact.contact.mortar_discrete_gradient_2d`:
  mortar with segment normals and standard multipliers.
* :mod:`~emcontact.contact.discrete_gradient`: Gonzalez's formula, momentum check.
"""

from emcontact.contact.discrete_gradient import (
    DELTA_PI_RTOL,
    gonzalez_discrete_gradient,
    net_force_and_torque_2d,
)
from emcontact.contact.invariants_2d import mortar_invariants_2d, mortar_invariants_jacobian_2d
from emcontact.contact.mortar_discrete_gradient_2d import (
    TANGENT_REL_STEP,
    TANGENT_SWITCH_RTOL,
    mortar_pair_tangent_2d,
    mortar_weighted_gap_discrete_gradient_2d,
)
from emcontact.contact.mortar_gap_2d import (
    mortar_gap_from_invariants_2d,
    mortar_weighted_gap_2d,
    mortar_weighted_gap_gradient_2d,
)
from emcontact.contact.mortar_segments_2d import mortar_integrals_2d, mortar_overlap_2d
from emcontact.contact.nts import (
    nts_constraint,
    nts_constraints,
    nts_convective_coordinate,
    nts_convective_coordinates,
    nts_discrete_gradient,
    nts_discrete_gradient_tangent,
    nts_discrete_gradients,
    nts_gap,
    nts_gaps,
    nts_gradient,
    nts_gradients,
)
from emcontact.contact.nts_selection import closest_segment, closest_segments
from emcontact.contact.pairs import (
    gather_pair_coordinates,
    mortar_pair_nodes,
    nodal_weighted_gaps_2d,
    nts_pair_nodes,
)
from emcontact.contact.search import (
    candidate_facet_pairs,
    candidate_segment_pairs,
    candidate_segment_pairs_brute_force,
)

__all__ = [
    "DELTA_PI_RTOL",
    "TANGENT_REL_STEP",
    "TANGENT_SWITCH_RTOL",
    "candidate_facet_pairs",
    "candidate_segment_pairs",
    "candidate_segment_pairs_brute_force",
    "closest_segment",
    "closest_segments",
    "gather_pair_coordinates",
    "gonzalez_discrete_gradient",
    "mortar_gap_from_invariants_2d",
    "mortar_integrals_2d",
    "mortar_invariants_2d",
    "mortar_invariants_jacobian_2d",
    "mortar_overlap_2d",
    "mortar_pair_nodes",
    "mortar_pair_tangent_2d",
    "mortar_weighted_gap_2d",
    "mortar_weighted_gap_discrete_gradient_2d",
    "mortar_weighted_gap_gradient_2d",
    "net_force_and_torque_2d",
    "nodal_weighted_gaps_2d",
    "nts_constraint",
    "nts_constraints",
    "nts_convective_coordinate",
    "nts_convective_coordinates",
    "nts_discrete_gradient",
    "nts_discrete_gradient_tangent",
    "nts_discrete_gradients",
    "nts_gap",
    "nts_gaps",
    "nts_gradient",
    "nts_gradients",
    "nts_pair_nodes",
]
