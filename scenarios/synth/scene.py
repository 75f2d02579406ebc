"""Compose one scene: pick a layout family and variant, then place the AV and traffic on it.

Variants decide the interaction: "conflict" scenes send cross traffic, oncoming traffic or
pedestrians towards the AV's path so that they arrive around the AV's own arrival; "quiet" scenes
hold cross traffic at a red light, keep pedestrians at the kerb and move everyone else along or away.
Layout shares are fixed (`LAYOUT_SHARES`) so that all six strata of the study occur.

Profile "known_truth" (`PROFILES`, `compose_known_truth`) composes a world where the AV's
interactions are open at t = 49 and decided inside the 6 s horizon, so that `coupling` shows in the
future and in the planner's costs: every scene is a junction whose AV meets two or three partner
vehicles (crossing or merging with its turn lane), each timed to reach its conflict point within
`KNOWN_TRUTH_CROSS_S` of the AV, so P(gives way) is far from 0 and 1. Every agent's approach window
is `KNOWN_TRUTH_LOOKAHEAD_S` (v * 2 s + 8 m from a conflict, `AgentPlan.lookahead_s`; the default
profile keeps `traffic.LOOKAHEAD_S` = 5 s), and the AV and every partner stand just outside it at
t = 49 (plus `KNOWN_TRUTH_MARGIN_M`), about 2.5-4 s from the conflict: no choice between them is
committed at t = 49 (it is drawn then, see `decisions`), the windows open within a fraction of a
second, and the crossing falls well inside the horizon, so who gives way decides which candidates
meet a partner. No vehicle follows the AV on its approach (the guard keeps what shares its lane
`KNOWN_TRUTH_AV_GUARD_M` behind its start, out of reach within the horizon): a follower that
follows the world's AV would rear-end every candidate braking harder than the world's AV in every
forecast mode, masking the interaction.
The timed agents keep their speed through the history (desired speed = initial speed, no vehicle
placed ahead of them on their approach, no walker on a crosswalk they cross), so the timing holds
at t = 49, and partners start within `KNOWN_TRUTH_REACH_M` of the AV at t = 49, so the reader
selects them. Crosswalk interactions stay (walkers elsewhere, pedestrians waiting at the kerb) but
are not the open ones: pedestrians always have priority. `KNOWN_TRUTH_SINGLE_ROUTE_SHARE` of the
scenes put the AV on a T junction's single-successor approach (single-route strata), and
`KNOWN_TRUTH_FAR_SHARE` of the others put it `KNOWN_TRUTH_FAR_M` before the junction (the "other"
multi-route strata; partners timed to its arrival there too), so all six strata occur.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from records.arrays import NDArrayFloat
from scenarios.synth import geometry as geo
from scenarios.synth import roads
from scenarios.synth.roads import RoadNetwork
from scenarios.synth.traffic import LOOKAHEAD_S, PATH_SPACING_M, AgentPlan, lane_conflicts

OBSERVED_S = 4.9  # t = 49 after t = 0
LAYOUT_SHARES = {
    "four_way": 0.34,
    "t_junction": 0.22,
    "fork": 0.13,
    "single_straight": 0.19,
    "single_curved": 0.12,
}
CONFLICT_SHARE = {
    "four_way": 0.58,
    "t_junction": 0.58,
    "fork": 0.5,
    "single_straight": 0.4,
    "single_curved": 0.4,
}
FAR_JUNCTION_SHARE = 0.15  # AV more than 50 m before the junction at t = 49
CITIES = ("synth-harbor", "synth-mesa", "synth-ridge")
PROFILES = ("default", "known_truth")
# known_truth (see the module docstring): junctions only; the AV and its partners timed at t = 49
KNOWN_TRUTH_LAYOUT_SHARES = {"four_way": 0.55, "t_junction": 0.45}
KNOWN_TRUTH_SINGLE_ROUTE_SHARE = 0.16  # the paper's single-route share (224 of 1,400)
KNOWN_TRUTH_AV_SPEED_MPS = (5.0, 12.0)
KNOWN_TRUTH_PARTNER_SPEED_MPS = (6.0, 12.0)
KNOWN_TRUTH_PARTNERS = (2, 3)
KNOWN_TRUTH_CROSS_S = (-0.8, 0.8)  # partner's time to the conflict minus the AV's, at t = 49
KNOWN_TRUTH_MARGIN_M = (0.3, 2.0)  # beyond the approach window at t = 49
KNOWN_TRUTH_LOOKAHEAD_S = 2.0  # every known-truth agent's approach window (`AgentPlan.lookahead_s`)
KNOWN_TRUTH_FAR_SHARE = 0.12  # multi-route scenes with the junction > 50 m ahead ("other" strata)
KNOWN_TRUTH_FAR_M = (52.0, 60.0)  # the AV's distance to the junction at t = 49 in those
KNOWN_TRUTH_FAR_AV_SPEED_MPS = (10.0, 13.0)
KNOWN_TRUTH_REACH_M = 90.0  # partners within this of the AV at t = 49 (the reader keeps actors <= 100 m)
KNOWN_TRUTH_TRIES = 20
KNOWN_TRUTH_GUARD_M = 15.0  # background traffic starts at least this far behind a timed queue
# and this far behind the AV, so that what shares its lane (cyclists, < 7.3 m/s) cannot reach its
# t = 49 position within the 6 s horizon: 60 m - (7.3 - 5) m/s * 4.9 s > 7.3 m/s * 6 s
KNOWN_TRUTH_AV_GUARD_M = 60.0
STATIC_TYPES = ("static", "background", "construction", "riderless_bicycle")


@dataclass(frozen=True)
class StaticObject:
    """A non-moving object beside the road (av2 types the reader must drop)."""

    object_type: str
    xy_m: NDArrayFloat  # (2,)
    heading_rad: float


@dataclass(frozen=True)
class Scene:
    """Everything the simulation and writers need; network and plans in the local frame."""

    layout: str
    variant: str
    city: str
    network: RoadNetwork
    plans: tuple[AgentPlan, ...]
    static_objects: tuple[StaticObject, ...]
    rotation_rad: float
    translation_m: NDArrayFloat  # (2,) local -> city frame


def lane_path(network: RoadNetwork, lane_ids: list[int]) -> tuple[NDArrayFloat, tuple[float, ...]]:
    """(K, 2) path at `PATH_SPACING_M` through consecutive lanes, and where each lane starts along it."""
    pieces, offsets, total_m = [], [], 0.0
    for k, lane_id in enumerate(lane_ids):
        line = network.lane_by_id[lane_id].centerline_m
        offsets.append(total_m)
        total_m += float(geo.arc_length_m(line)[-1])
        pieces.append(line if k == 0 else line[1:])
    return geo.resample(np.concatenate(pieces), PATH_SPACING_M), tuple(offsets)


def random_route(
    network: RoadNetwork, start: list[int], min_length_m: float, rng: np.random.Generator
) -> list[int]:
    """Extend a lane chain along random successors until it is `min_length_m` long or the map ends."""
    route = list(start)
    length_m = sum(network.lane_by_id[i].length_m for i in route)
    while length_m < min_length_m:
        successors = network.lane_by_id[route[-1]].successors
        if not successors:
            break
        route.append(int(successors[rng.integers(len(successors))]))
        length_m += network.lane_by_id[route[-1]].length_m
    return route


class _Placer:
    """Builds agent plans on one network and keeps vehicles on the same start lane apart."""

    def __init__(
        self, network: RoadNetwork, rng: np.random.Generator, lookahead_s: float = LOOKAHEAD_S
    ) -> None:
        self.network, self.rng = network, rng
        self.lookahead_s = lookahead_s  # every plan's approach window (`AgentPlan.lookahead_s`)
        self.plans: list[AgentPlan] = []
        self._taken: list[tuple[NDArrayFloat, float]] = []  # (position at t = 0, clearance radius)
        self.guard_m: dict[int, float] = {}  # start lane -> vehicles there must start behind this

    def guard_behind(self, start_lane: int, s_m: float) -> None:
        """Later vehicles starting on `start_lane` must start behind `s_m` (none ahead of a timed queue)."""
        self.guard_m[start_lane] = min(self.guard_m.get(start_lane, np.inf), s_m)

    def free(self, xy_m: NDArrayFloat, radius_m: float) -> bool:
        return all(np.hypot(*(xy_m - p)) > max(r, radius_m) for p, r in self._taken)

    def vehicle(
        self,
        route: list[int],
        s0_m: float,
        speed_mps: float,
        *,
        kind: str = "vehicle",
        held: bool = False,
        lateral_m: float = 0.0,
        force: bool = False,
        desired_factor: float | None = None,
    ) -> AgentPlan | None:
        """A vehicle at `s0_m` along `route` (None where taken); desired speed drawn unless given."""
        if not force and s0_m > self.guard_m.get(route[0], np.inf):
            return None
        path_m, offsets = lane_path(self.network, route)
        s0_m = float(np.clip(s0_m, 0.0, (len(path_m) - 1) * PATH_SPACING_M - 1.0))
        xy = path_m[int(s0_m / PATH_SPACING_M)]
        radius_m = 14.0 if kind == "bus" else (4.0 if kind in ("cyclist", "motorcyclist") else 8.0)
        if not force and not self.free(xy, radius_m):
            return None
        plan = AgentPlan(
            kind,
            path_m,
            tuple(route),
            offsets,
            s0_m,
            0.0 if held else speed_mps,
            speed_mps * (float(self.rng.uniform(0.95, 1.12)) if desired_factor is None else desired_factor),
            lateral_m,
            held,
            self.lookahead_s,
        )
        self._taken.append((xy, radius_m))
        self.plans.append(plan)
        return plan

    def pedestrian(
        self, walk_line_m: NDArrayFloat, progress_at_49_m: float, speed_mps: float, *, held: bool = False
    ) -> AgentPlan:
        """A pedestrian on a crossing line, extended onto the pavement so walkers can start early."""
        direction = walk_line_m[1] - walk_line_m[0]
        length_m = float(np.hypot(*direction))
        direction = direction / length_m
        lead_in_m = 10.0
        start_m = walk_line_m[0] - lead_in_m * direction
        path_m = geo.resample(np.stack([start_m, walk_line_m[1] + 3.0 * direction]), PATH_SPACING_M)
        s0_m = float(
            np.clip(lead_in_m + progress_at_49_m - (0.0 if held else speed_mps * OBSERVED_S), 0.0, None)
        )
        plan = AgentPlan(
            "pedestrian",
            path_m,
            (),
            (),
            s0_m,
            0.0 if held else speed_mps,
            speed_mps,
            float(self.rng.uniform(-0.8, 0.8)),
            held,
            self.lookahead_s,
        )
        self.plans.append(plan)
        return plan


def _chain_length_m(network: RoadNetwork, chain: tuple[int, ...]) -> float:
    return sum(network.lane_by_id[i].length_m for i in chain)


def _build_network(layout: str, rng: np.random.Generator, conflict: bool) -> RoadNetwork:
    if layout == "four_way":
        return roads.build_junction(rng, 4, int(rng.choice([1, 2], p=[0.4, 0.6])))
    if layout == "t_junction":
        return roads.build_junction(rng, 3, int(rng.choice([1, 2], p=[0.5, 0.5])))
    if layout == "fork":
        return roads.build_fork(rng, with_crosswalk=conflict or rng.random() < 0.3)
    curved = layout == "single_curved"
    return roads.build_single_road(
        rng, curved, with_crosswalk=conflict or rng.random() < 0.3, bike_lanes=rng.random() < 0.5
    )


def compose_scene(rng: np.random.Generator, profile: str = "default") -> Scene:
    """Draw one scene of `profile` (`PROFILES`): layout, variant, AV, traffic, pedestrians, statics."""
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    if profile == "known_truth":
        return compose_known_truth(rng)
    names = list(LAYOUT_SHARES)
    layout = names[int(rng.choice(len(names), p=np.array(list(LAYOUT_SHARES.values()))))]
    conflict = bool(rng.random() < CONFLICT_SHARE[layout])
    network = _build_network(layout, rng, conflict)
    placer = _Placer(network, rng)
    junction = layout in ("four_way", "t_junction")

    # --- the AV: approach chain, distance to the branch point at t = 49, speed
    av_chain = list(network.av_chains[int(rng.integers(len(network.av_chains)))])
    chain_m = _chain_length_m(network, tuple(av_chain))
    av_speed = float(rng.uniform(6.0, 13.0))
    if junction or layout == "fork":
        far = rng.random() < FAR_JUNCTION_SHARE
        d49_m = float(rng.uniform(58.0, 80.0) if far else rng.uniform(10.0, 40.0))
        s49_m = chain_m - d49_m
    else:
        s49_m = roads.ARM_LENGTH_M - float(rng.uniform(15.0, 45.0))
    av_route = random_route(network, av_chain[:1], s49_m + av_speed * 6.5 + 120.0, rng)
    av = placer.vehicle(av_route, s49_m - av_speed * OBSERVED_S, av_speed, force=True)
    assert av is not None  # forced
    av_arrival_s = OBSERVED_S + (chain_m - s49_m) / av_speed

    # --- traffic sharing the AV's approach: a leader and followers
    if rng.random() < 0.6:
        placer.vehicle(
            random_route(network, av_chain[:1], 450.0, rng),
            av.s0_m + rng.uniform(18.0, 45.0),
            av_speed * rng.uniform(0.9, 1.1),
        )
    _followers(placer, av_chain, av.s0_m, av_speed, rng)

    other_chains = _other_chains(network, av_chain)
    av_arm_chains = [
        c
        for c in other_chains
        if np.hypot(
            *(network.lane_by_id[c[-1]].centerline_m[-1] - network.lane_by_id[av_chain[-1]].centerline_m[-1])
        )
        < 12.0
        and junction
    ]
    cross_chains = [c for c in other_chains if c not in av_arm_chains]

    if conflict and junction:
        # cross and oncoming traffic timed to arrive near the AV's arrival, each with a queue behind
        for _ in range(int(rng.integers(2, 5))):
            chain = cross_chains[int(rng.integers(len(cross_chains)))]
            route = random_route(network, list(chain), _chain_length_m(network, chain) + 150.0, rng)
            speed = float(rng.uniform(6.0, 13.0))
            arrive_s = av_arrival_s + float(rng.uniform(-3.0, 3.0))
            lead = placer.vehicle(route, _chain_length_m(network, chain) - speed * arrive_s, speed)
            if lead is not None:
                _queue(placer, chain, lead.s0_m, speed, rng)
    elif junction:
        # red light for the cross street: queues standing at the stop line
        for chain in cross_chains:
            if rng.random() < 0.7:
                stop_m = _chain_length_m(network, chain) - 7.0
                for k in range(int(rng.integers(1, 4))):
                    placer.vehicle(list(chain), stop_m - 8.0 * k, 0.0, held=True)
    _surroundings(placer, layout, conflict, av_chain, other_chains)
    return _finish(placer, layout, "conflict" if conflict else "quiet")


def _other_chains(network: RoadNetwork, av_chain: list[int]) -> list[tuple[int, ...]]:
    """Vehicle entry chains other than the AV's."""
    return [
        c
        for c in network.entry_chains
        if c[0] != av_chain[0] and network.lane_by_id[c[0]].lane_type == "VEHICLE"
    ]


def _followers(
    placer: _Placer, av_chain: list[int], av_s0_m: float, av_speed: float, rng: np.random.Generator
) -> None:
    """Zero to two vehicles following the AV on its approach."""
    for k in range(int(rng.integers(0, 3))):
        placer.vehicle(
            random_route(placer.network, av_chain[:1], 450.0, rng),
            av_s0_m - 12.0 * (k + 1) - rng.uniform(0, 8),
            av_speed * rng.uniform(0.9, 1.05),
        )


def _queue(
    placer: _Placer, chain: tuple[int, ...], lead_s0_m: float, speed: float, rng: np.random.Generator
) -> list[AgentPlan]:
    """Zero to two vehicles queued behind a lead vehicle on `chain`."""
    queued = []
    for k in range(int(rng.integers(0, 3))):
        plan = placer.vehicle(
            random_route(placer.network, list(chain), 400.0, rng),
            lead_s0_m - 12.0 * (k + 1) - rng.uniform(0, 10),
            speed,
        )
        if plan is not None:
            queued.append(plan)
    return queued


def _surroundings(
    placer: _Placer,
    layout: str,
    conflict: bool,
    av_chain: list[int],
    other_chains: list[tuple[int, ...]],
    keep_clear: tuple[NDArrayFloat, ...] = (),
) -> None:
    """Far and departed traffic, pedestrians, parked cars, cyclists, buses, motorcyclists.

    Walking pedestrians avoid crosswalks that cross any of the (K, 2) paths in `keep_clear`.
    """
    network, rng = placer.network, placer.rng
    junction = layout in ("four_way", "t_junction")
    # far-away traffic on every entry, and traffic that already left the junction
    for chain in other_chains:
        if rng.random() < 0.85:
            route = random_route(network, list(chain), 400.0, rng)
            speed = float(rng.uniform(7.0, 13.0))
            if junction:
                placer.vehicle(route, rng.uniform(0.0, 25.0), speed)
                placer.vehicle(route, rng.uniform(40.0, 70.0), speed)
                if rng.random() < 0.8:
                    placer.vehicle(
                        route, _chain_length_m(network, chain) + 45.0 + rng.uniform(0.0, 60.0), speed
                    )
            else:
                for _ in range(int(rng.integers(1, 4))):
                    placer.vehicle(route, rng.uniform(0.0, 300.0), speed)

    # --- pedestrians
    crosswalks = list(network.crosswalks)
    open_walks = [c for c in crosswalks if not any(_crosses(path, c.walk_line_m) for path in keep_clear)]
    if conflict and open_walks:
        walkers = int(rng.integers(2, 6)) if not junction else int(rng.integers(0, 4))
        for _ in range(walkers):
            line = open_walks[int(rng.integers(len(open_walks)))].walk_line_m
            line = line if rng.random() < 0.5 else line[::-1].copy()
            width_m = float(np.hypot(*(line[1] - line[0])))
            placer.pedestrian(line, float(rng.uniform(-1.0, 0.6 * width_m)), float(rng.uniform(1.0, 1.6)))
    for _ in range(int(rng.integers(0, 4))) if crosswalks else ():
        line = crosswalks[int(rng.integers(len(crosswalks)))].walk_line_m
        line = line if rng.random() < 0.5 else line[::-1].copy()
        placer.pedestrian(line, -float(rng.uniform(1.5, 4.0)), 1.3, held=True)

    # --- parked cars at the kerb and pedestrians on the pavement, walking along the road
    for _ in range(int(rng.integers(1, 6))):
        chain = network.entry_chains[int(rng.integers(len(network.entry_chains)))]
        lane = network.lane_by_id[chain[int(rng.integers(max(1, len(chain) - 2)))]]
        mid = lane.centerline_m[len(lane.centerline_m) // 2]
        normal = geo.left_normals(lane.centerline_m)[len(lane.centerline_m) // 2]
        tangent = np.array([normal[1], -normal[0]])
        kerb = mid - normal * (0.5 * lane.width_m + float(rng.uniform(1.2, 1.8)))
        if rng.random() < 0.5:
            path_m = geo.resample(np.stack([kerb - 2.0 * tangent, kerb + 2.0 * tangent]), PATH_SPACING_M)
            if placer.free(kerb, 6.0):
                placer.plans.append(
                    AgentPlan("vehicle", path_m, (), (), 2.0, 0.0, 0.0, 0.0, True, placer.lookahead_s)
                )
        else:
            walk = np.stack([kerb - normal * 2.0 - 15.0 * tangent, kerb - normal * 2.0 + 15.0 * tangent])
            placer.pedestrian(
                walk if rng.random() < 0.5 else walk[::-1].copy(),
                float(rng.uniform(0.0, 10.0)),
                float(rng.uniform(0.9, 1.5)),
            )

    # --- cyclists, buses, motorcyclists
    bike_chains = [c for c in network.entry_chains if network.lane_by_id[c[0]].lane_type == "BIKE"]
    for _ in range(int(rng.integers(0, 3))):
        if bike_chains:
            chain = bike_chains[int(rng.integers(len(bike_chains)))]
            placer.vehicle(
                random_route(network, list(chain[:1]), 300.0, rng),
                rng.uniform(0.0, 300.0),
                float(rng.uniform(3.5, 6.5)),
                kind="cyclist",
            )
        else:
            chain = (
                tuple(av_chain) if rng.random() < 0.5 else other_chains[int(rng.integers(len(other_chains)))]
            )
            placer.vehicle(
                random_route(network, list(chain[:1]), 300.0, rng),
                rng.uniform(0.0, 150.0),
                float(rng.uniform(3.5, 6.5)),
                kind="cyclist",
                lateral_m=-1.1,
            )
    for kind, share in (("bus", 0.15), ("motorcyclist", 0.08)):
        if rng.random() < share:
            chain = other_chains[int(rng.integers(len(other_chains)))]
            placer.vehicle(
                random_route(network, list(chain[:1]), 400.0, rng),
                rng.uniform(0.0, 60.0),
                float(rng.uniform(7.0, 12.0)),
                kind=kind,
            )


def _crosses(path_m: NDArrayFloat, walk_line_m: NDArrayFloat, within_m: float = 1.0) -> bool:
    """Whether a (K, 2) path comes within `within_m` of a crosswalk's walking line (with pavements)."""
    unit = (walk_line_m[1] - walk_line_m[0]) / float(np.hypot(*(walk_line_m[1] - walk_line_m[0])))
    a, b = walk_line_m[0] - 10.0 * unit, walk_line_m[1] + 3.0 * unit  # as `_Placer.pedestrian` walks
    u = np.clip((path_m - a) @ (b - a) / float((b - a) @ (b - a)), 0.0, 1.0)
    return bool(np.min(np.hypot(*(path_m - a - u[:, None] * (b - a)).T)) < within_m)


def _finish(placer: _Placer, layout: str, variant: str) -> Scene:
    """Static objects beside the road, the city and the local -> city transform; the Scene."""
    rng = placer.rng
    statics = []
    lanes = placer.network.lanes
    for _ in range(int(rng.integers(2, 9))):
        lane = lanes[int(rng.integers(len(lanes)))]
        k = int(rng.integers(len(lane.centerline_m)))
        normal = geo.left_normals(lane.centerline_m)[k]
        xy = lane.centerline_m[k] + normal * float(rng.choice([-1.0, 1.0]) * rng.uniform(7.0, 14.0))
        statics.append(
            StaticObject(
                STATIC_TYPES[int(rng.integers(len(STATIC_TYPES)))], xy, float(rng.uniform(-np.pi, np.pi))
            )
        )
    return Scene(
        layout=layout,
        variant=variant,
        city=CITIES[int(rng.integers(len(CITIES)))],
        network=placer.network,
        plans=tuple(placer.plans),
        static_objects=tuple(statics),
        rotation_rad=float(rng.uniform(-np.pi, np.pi)),
        translation_m=rng.uniform(500.0, 6000.0, 2).round(1),
    )


@dataclass(frozen=True)
class _Option:
    """A partner approach whose turn lane meets the AV's: where on each path."""

    chain: tuple[int, ...]
    turn: int
    av_conflict_m: float  # along the AV's path
    conflict_m: float  # along the partner's path


def _partner_options(
    network: RoadNetwork, conflicts: dict, av_chain: list[int], av_turn: int
) -> list[_Option]:
    """Every (other approach, turn lane) that crosses or merges with the AV's turn lane."""
    av_chain_m = _chain_length_m(network, tuple(av_chain))
    options = []
    for chain in _other_chains(network, av_chain):
        for turn in network.lane_by_id[chain[-1]].successors:
            if (av_turn, turn) in conflicts:
                s_av, s_other = conflicts[(av_turn, turn)]
                options.append(
                    _Option(chain, int(turn), av_chain_m + s_av, _chain_length_m(network, chain) + s_other)
                )
    return options


def _window_m(speed_mps: float, rng: np.random.Generator) -> float:
    """Distance to a conflict just outside the known-truth approach window at `speed_mps` (see `gates`)."""
    return speed_mps * KNOWN_TRUTH_LOOKAHEAD_S + 8.0 + float(rng.uniform(*KNOWN_TRUTH_MARGIN_M))


def compose_known_truth(rng: np.random.Generator) -> Scene:
    """A junction scene whose AV interactions are undecided at t = 49 (module docstring)."""
    single = bool(rng.random() < KNOWN_TRUTH_SINGLE_ROUTE_SHARE)
    if single:  # a T junction's stem of two lanes: each lane has one way on
        layout = "t_junction"
        network = roads.build_junction(rng, 3, 2)
        av_chains = [c for c in network.entry_chains if len(network.lane_by_id[c[-1]].successors) == 1]
    else:
        names = list(KNOWN_TRUTH_LAYOUT_SHARES)
        layout = names[int(rng.choice(len(names), p=np.array(list(KNOWN_TRUTH_LAYOUT_SHARES.values()))))]
        network = _build_network(layout, rng, True)
        av_chains = list(network.av_chains)
    conflicts = lane_conflicts(network)
    placer = _Placer(network, rng, KNOWN_TRUTH_LOOKAHEAD_S)

    # --- the AV's approach and turn, among those that meet at least one other approach
    for _ in range(50):
        av_chain = list(av_chains[int(rng.integers(len(av_chains)))])
        chain_m = _chain_length_m(network, tuple(av_chain))
        av_route = random_route(network, av_chain, chain_m + 250.0, rng)
        av_turn = av_route[len(av_chain)]
        options = _partner_options(network, conflicts, av_chain, av_turn)
        if options:
            break
    else:
        raise RuntimeError(f"no {layout} approach of the AV meets another approach's turn lane")
    order = rng.permutation(len(options))
    chosen: list[_Option] = []
    n_partners = int(rng.integers(KNOWN_TRUTH_PARTNERS[0], KNOWN_TRUTH_PARTNERS[1] + 1))
    for k in order:  # at most one partner per approach
        if len(chosen) < n_partners and options[k].chain not in [c.chain for c in chosen]:
            chosen.append(options[k])

    # --- the AV just outside its window for the first partner conflict at t = 49 (or, in a far
    # scene, more than 50 m before the junction), speed held
    if not single and rng.random() < KNOWN_TRUTH_FAR_SHARE:
        av_speed = float(rng.uniform(*KNOWN_TRUTH_FAR_AV_SPEED_MPS))
        s49_m = chain_m - float(rng.uniform(*KNOWN_TRUTH_FAR_M))
    else:
        av_speed = float(rng.uniform(*KNOWN_TRUTH_AV_SPEED_MPS))
        s49_m = min(c.av_conflict_m for c in chosen) - _window_m(av_speed, rng)
    av = placer.vehicle(av_route, s49_m - av_speed * OBSERVED_S, av_speed, force=True, desired_factor=1.0)
    assert av is not None  # no followers: see the module docstring
    placer.guard_behind(av_chain[0], av.s0_m - KNOWN_TRUTH_AV_GUARD_M)

    # --- partners: each reaches its conflict within KNOWN_TRUTH_CROSS_S of the AV, outside its window
    timed = [av]
    av_xy49_m = av.path_m[int(s49_m / PATH_SPACING_M)]
    for option in chosen:
        route = random_route(network, [*option.chain, option.turn], option.conflict_m + 200.0, rng)
        path_m, _ = lane_path(network, route)
        av_time_s = (option.av_conflict_m - s49_m) / av_speed
        for _ in range(KNOWN_TRUTH_TRIES):  # a speed and timing that keep it within reach of the AV
            speed = float(rng.uniform(*KNOWN_TRUTH_PARTNER_SPEED_MPS))
            time_s = av_time_s + float(rng.uniform(*KNOWN_TRUTH_CROSS_S))
            s49_partner_m = option.conflict_m - max(speed * time_s, _window_m(speed, rng))
            xy49_m = path_m[int(np.clip(s49_partner_m / PATH_SPACING_M, 0, len(path_m) - 1))]
            if s49_partner_m >= speed * OBSERVED_S and np.hypot(*(xy49_m - av_xy49_m)) <= KNOWN_TRUTH_REACH_M:
                break
        else:
            continue
        lead = placer.vehicle(route, s49_partner_m - speed * OBSERVED_S, speed, desired_factor=1.0)
        if lead is None:
            continue
        timed.append(lead)
        queued = _queue(placer, option.chain, lead.s0_m, speed, rng)
        tail_m = min([lead.s0_m, *(q.s0_m for q in queued)])
        placer.guard_behind(option.chain[0], tail_m - KNOWN_TRUTH_GUARD_M)
    _surroundings(
        placer, layout, True, av_chain, _other_chains(network, av_chain), tuple(p.path_m for p in timed)
    )
    return _finish(placer, layout, "conflict")
