"""Settings of part segmentation (lengths in m, angles in rad)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SegmentationParams:
    """Segmentation settings (lengths in m).

    ``wall_margin``/``floor_margin``/``insert_margin``: content starts this far inside the inner
    walls, above the floor and above the insert blocks. ``max_above_rim``: content may stick
    out of the box this far. ``min_valid_fraction``: a view needs this share of finite depth
    inside the box's inner opening. ``support_window_px``/``support_link``: Euclidean
    clustering of supports (pixel window, link distance). ``pipe_window_px``/``pipe_link``: the
    same for pipes, on points smoothed over ``smooth_px`` px within ``smooth_band`` in z (the
    wrist camera's σ_z is ≈ 3 mm on rubber at 0.45 m); pixels lying ``valley_depth`` below the
    mean height around them (``valley_px`` window) are creases between hoses and join no
    cluster. For every kind, pixels with less than ``min_support`` of their smoothing window
    within ``smooth_band`` are flying pixels (between a part's edge and what lies behind it)
    and are dropped from the content. Links between pipe pixels are also refused where the
    surface turns concave by more than ``concave_tol`` (normals over ``normal_px`` px).
    ``min_points``: smaller clusters are dropped as noise. A pipe cluster whose median
    visible width is above ``split_width`` hose diameters (two hoses pressed together at one
    height, the groove between them too shallow for a crease) is clustered again with
    ``split_link`` and ``split_concave_tol`` (:func:`_split_wide`). The kept clusters then
    grow back over the content pixels they left out (creases, flying pixels, small
    fragments), up to ``grow_px`` px, each step within ``grow_link`` (:func:`_grow_kernel`);
    the points of a segment are its cluster's, its mask is the grown region. Content that no
    grown region reached goes, as whole connected pieces of at least ``claim_min_px`` px, to the
    one pipe whose hose volume around its centre line holds ``claim_share`` of it (radius plus
    ``claim_tol``; hidden stretches up to ``claim_chord`` bridged: :func:`_claim_leftovers`).
    ``fill_px``: holes (no depth) of a mask up to this radius are closed. ``bin``: centre-line
    bin length of pipes; ``cylinder_tol``: largest deviation of the centre line from one
    cylinder piece. ``max_fit_points``: fits use at most about this many points.
    ``pipe_min_width``: a pipe segment's median visible width is at least this many hose
    diameters (a hose lying beside a higher one shows a strip). ``top_band``: a part's top
    height is the median of its points within this of its 95th height percentile (unbiased
    by the axial noise on a flat top). Pieces of one hose cut by a hose lying across it are joined
    (:func:`merge_occluded`, :func:`join_cost`; ``merge_*``, height map of ``occluder_cell``;
    ``merge_weights``: the join's log-odds (:func:`join_costs`), fitted by logistic regression on
    the 3216 candidate joins of 200 dev views — suite seeds 7000… and 11000…, never the benchmark's
    — with the weight of an open hidden stretch raised to −6 by hand, as that is physical evidence
    against the join, and the bias raised by 7 on the precision and recall of dev views (the
    regression judges each candidate pair alone; the joins taken are the set of least total
    cost, :func:`assign_joins`); a joined chain of pieces and gaps is at most
    ``merge_max_length`` hoses long) at their ends from :func:`piece_ends` (``short_piece``,
    ``short_min_spread``, ``end_radius``; a piece shorter than ``short_piece`` joined at both
    ends bridges only two ends that are a likely join themselves), with the ends' height slopes
    over ``slope_bins`` centre-line bins (:func:`end_slopes`). ``pipe_min_length``: a
    pipe segment (after joining) whose centre line is shorter is a fragment that cannot be told
    apart from the end of a hose hidden elsewhere, and is returned as ``UNKNOWN``.
    """

    wall_margin: float = 0.010
    floor_margin: float = 0.006
    insert_margin: float = 0.008
    max_above_rim: float = 0.12
    min_valid_fraction: float = 0.05
    support_window_px: int = 3
    support_link: float = 0.008
    pipe_window_px: int = 2
    pipe_link: float = 0.005
    smooth_px: int = 2
    smooth_band: float = 0.008
    valley_px: int = 6
    valley_depth: float = 0.0015
    min_support: float = 0.5
    normal_px: int = 3
    concave_tol: float = 0.5
    min_points: int = 250
    fill_px: int = 3
    bin: float = 0.02
    cylinder_tol: float = 0.006
    max_fit_points: int = 2000
    top_band: float = 0.015
    occluder_cell: float = 0.004
    merge_gap: float = 0.30
    merge_angle_deg: float = 70.0
    merge_top_tol: float = 0.005
    merge_weights: tuple[float, ...] = (
        13.3,
        -36.95,
        -113.97,
        -30.03,
        3.32,
        -6.0,
        12.92,
        21.27,
        260.51,
        74.82,
        -45.38,
        79.26,
        292.17,
    )
    merge_max_length: float = 1.0
    pipe_min_width: float = 0.25
    pipe_min_length: float = 0.10
    grow_link: float = 0.006
    grow_px: int = 10
    short_piece: float = 0.06
    split_width: float = 1.5
    split_link: float = 0.002
    split_concave_tol: float = 0.15
    end_radius: float = 0.035
    short_min_spread: float = 0.02
    slope_bins: int = 4
    claim_min_px: int = 20
    claim_tol: float = 0.012
    claim_share: float = 0.8
    claim_chord: float = 0.22
