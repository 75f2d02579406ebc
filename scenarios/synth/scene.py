"""Compose one scene: pick a layout family and variant, then place the AV and traffic on it.

Variants decide the interaction: "conflict" scenes send cross traffic, oncoming traffic or
pedestrians towards the AV's path so that they arrive around the AV's own arrival; "quiet" scenes
hold cross traffic at a red light, keep pedestrians at the kerb and move everyone else along or away.
Layout shares are fixed (`LAYOUT_SHARES`) so that all six strata of the study occur.

Profile "known_truth" (`PROFILES`) composes junction conflict scenes only, with the AV and the
cross traffic still outside their approach windows at t = 49, so that who gives way to the AV is
undecided at t = 49 (drawn then, see `decisions`) and `coupling` shows in the future.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from records.arrays import NDArrayFloat
from scenarios.synth import geometry as geo
from scenarios.synth import roads
from scenarios.synth.roads import RoadNetwork
from scenarios.synth.traffic import PATH_SPACING_M, AgentPlan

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
# known_truth: junctions only, always with cross traffic, the AV and the cross traffic placed so that
# no AV conflict's gate is open at t = 49 (AV lead = time to the stop line beyond the 5 s window)
KNOWN_TRUTH_LAYOUT_SHARES = {"four_way": 0.6, "t_junction": 0.4}
KNOWN_TRUTH_AV_LEAD_S = (5.1, 5.6)
KNOWN_TRUTH_CROSS_S = (-0.8, 0.8)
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

    def __init__(self, network: RoadNetwork, rng: np.random.Generator) -> None:
        self.network, self.rng = network, rng
        self.plans: list[AgentPlan] = []
        self._taken: list[tuple[NDArrayFloat, float]] = []  # (position at t = 0, clearance radius)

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
    ) -> AgentPlan | None:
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
            speed_mps * float(self.rng.uniform(0.95, 1.12)),
            lateral_m,
            held,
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
    """Draw one scene: layout, variant, AV, traffic, pedestrians, cyclists and static objects."""
    if profile not in PROFILES:
        raise ValueError(f"profile must be one of {', '.join(PROFILES)}, got {profile!r}")
    known_truth = profile == "known_truth"
    shares = KNOWN_TRUTH_LAYOUT_SHARES if known_truth else LAYOUT_SHARES
    names = list(shares)
    layout = names[int(rng.choice(len(names), p=np.array(list(shares.values()))))]
    conflict = bool(rng.random() < (1.0 if known_truth else CONFLICT_SHARE[layout]))
    network = _build_network(layout, rng, conflict)
    placer = _Placer(network, rng)
    junction = layout in ("four_way", "t_junction")

    # --- the AV: approach chain, distance to the branch point at t = 49, speed
    av_chain = list(network.av_chains[int(rng.integers(len(network.av_chains)))])
    chain_m = _chain_length_m(network, tuple(av_chain))
    av_speed = float(rng.uniform(6.0, 13.0))
    if junction or layout == "fork":
        if known_truth:  # just outside every approach window at t = 49: the choices are still open
            d49_m = av_speed * float(rng.uniform(*KNOWN_TRUTH_AV_LEAD_S)) + 8.0
        else:
            far = rng.random() < FAR_JUNCTION_SHARE
            d49_m = float(rng.uniform(58.0, 80.0) if far else rng.uniform(10.0, 40.0))
        s49_m = chain_m - d49_m
    else:
        s49_m = roads.ARM_LENGTH_M - float(rng.uniform(15.0, 45.0))
    av_route = random_route(network, av_chain[:1], s49_m + av_speed * 6.5 + 120.0, rng)
    av = placer.vehicle(av_route, s49_m - av_speed * OBSERVED_S, av_speed, force=True)
    av_arrival_s = OBSERVED_S + (chain_m - s49_m) / av_speed

    # --- traffic sharing the AV's approach: a leader and followers
    if rng.random() < 0.6:
        placer.vehicle(
            random_route(network, av_chain[:1], 450.0, rng),
            av.s0_m + rng.uniform(18.0, 45.0),
            av_speed * rng.uniform(0.9, 1.1),
        )
    for k in range(int(rng.integers(0, 3))):
        placer.vehicle(
            random_route(network, av_chain[:1], 450.0, rng),
            av.s0_m - 12.0 * (k + 1) - rng.uniform(0, 8),
            av_speed * rng.uniform(0.9, 1.05),
        )

    other_chains = [
        c
        for c in network.entry_chains
        if c[0] != av_chain[0] and network.lane_by_id[c[0]].lane_type == "VEHICLE"
    ]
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
            arrive_s = av_arrival_s + float(
                rng.uniform(*(KNOWN_TRUTH_CROSS_S if known_truth else (-3.0, 3.0)))
            )
            lead = placer.vehicle(route, _chain_length_m(network, chain) - speed * arrive_s, speed)
            if lead is not None:
                for k in range(int(rng.integers(0, 3))):
                    placer.vehicle(
                        random_route(network, list(chain), 400.0, rng),
                        lead.s0_m - 12.0 * (k + 1) - rng.uniform(0, 10),
                        speed,
                    )
    elif junction:
        # red light for the cross street: queues standing at the stop line
        for chain in cross_chains:
            if rng.random() < 0.7:
                stop_m = _chain_length_m(network, chain) - 7.0
                for k in range(int(rng.integers(1, 4))):
                    placer.vehicle(list(chain), stop_m - 8.0 * k, 0.0, held=True)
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
    if conflict and crosswalks:
        walkers = int(rng.integers(2, 6)) if not junction else int(rng.integers(0, 4))
        for _ in range(walkers):
            line = crosswalks[int(rng.integers(len(crosswalks)))].walk_line_m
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
                placer.plans.append(AgentPlan("vehicle", path_m, (), (), 2.0, 0.0, 0.0, 0.0, True))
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
            chain = av_chain if rng.random() < 0.5 else other_chains[int(rng.integers(len(other_chains)))]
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

    # --- static and background objects beside the road
    statics = []
    lanes = network.lanes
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
        variant="conflict" if conflict else "quiet",
        city=CITIES[int(rng.integers(len(CITIES)))],
        network=network,
        plans=tuple(placer.plans),
        static_objects=tuple(statics),
        rotation_rad=float(rng.uniform(-np.pi, np.pi)),
        translation_m=rng.uniform(500.0, 6000.0, 2).round(1),
    )
