"""The generated town: determinism, street layout, object sizes, agents that never collide."""

import numpy as np
import pytest

from skyeye_core.classes import fv_id
from skyeye_core.errors import InputError
from skyeye_core.sim import SMALL_TOWN, generate_world
from skyeye_core.sim.ground import FOOTPRINT, MATERIAL_MASK, ROAD, SIDEWALK, VERGE
from skyeye_core.sim.objects import Material


@pytest.fixture(scope="module")
def world():
    return generate_world(3, SMALL_TOWN)


def test_same_seed_same_town_other_seed_other_town(world):
    again = generate_world(3, SMALL_TOWN, cache=False)
    assert np.array_equal(again.ground.data, world.ground.data)
    assert np.array_equal(again.static.center, world.static.center)
    assert np.array_equal(again.ego.path.pts, world.ego.path.pts)
    other = generate_world(4, SMALL_TOWN)
    assert other.ground.data.shape != world.ground.data.shape or not np.array_equal(other.ground.data, world.ground.data)


def test_street_network_has_intersections_curves_and_a_cross_section(world):
    net = world.network
    degrees = [len(net.incident(i)) for i in range(len(net.nodes))]
    assert max(degrees) >= 3 and min(degrees) >= 2  # T or X junctions, no dead ends
    bends = []
    for r in net.roads:
        chord = r.pts[-1] - r.pts[0]
        n = np.array([-chord[1], chord[0]]) / np.linalg.norm(chord)
        bends.append(np.max(np.abs((r.pts - r.pts[0]) @ n)))
    assert max(bends) > 4.0  # at least one curved street
    mats = np.bincount((world.ground.data & MATERIAL_MASK).ravel(), minlength=8)
    for m in (ROAD, SIDEWALK, VERGE, FOOTPRINT):
        assert mats[m] > 0
    assert np.any(world.ground.data & 0x80)  # lane markings


def test_object_sizes_are_realistic(world):
    s = world.static
    car_body = (s.material == Material.PAINT) & (s.fv_class == fv_id("car"))
    L = 2 * s.half[car_body, 0]
    assert car_body.sum() >= 5 and np.all((L > 4.0) & (L < 5.0)) and np.all((2 * s.half[car_body, 1] > 1.7) & (2 * s.half[car_body, 1] < 1.95))
    bld = s.fv_class == fv_id("building")
    heights = 2 * s.half[bld, 2]
    assert bld.sum() >= 20 and heights.min() > 5.0 and heights.max() < 30.0 and np.ptp(heights) > 6.0
    assert np.ptp(2 * s.half[bld, 0]) > 5.0  # varied footprints
    kinds = {}
    for a in world.agents:
        kinds.setdefault(int(a.prims.fv_class[0]), []).append(a)
    trucks = [2 * a.half_len_m for a in kinds.get(fv_id("truck"), [])]
    assert trucks and all(8.0 <= t <= 12.0 for t in trucks)
    people = kinds.get(fv_id("person"), [])
    assert people and all(1.55 < (a.prims.center[:, 2] + a.prims.half[:, 2]).max() < 1.95 for a in people)
    assert kinds.get(fv_id("two_wheeler")) and kinds.get(fv_id("car"))


def test_agents_keep_clear_of_the_ego(world):
    t = np.arange(0.0, SMALL_TOWN.population.horizon_s, 0.1)
    exy, eyaw = world.ego.pose_at(t)
    centre = exy + world.ego.body_offset_m * np.stack([np.cos(eyaw), np.sin(eyaw)], 1)
    moving = [a for a in world.agents if a.on_road]
    assert len(moving) >= 4
    for a in moving:
        xy, _ = a.pose_at(t)
        assert np.min(np.linalg.norm(xy - centre, axis=1)) > a.half_wid_m + world.ego.half_wid_m


def test_ego_stays_on_the_road_at_driving_speed(world):
    t = np.arange(0.0, 60.0, 0.1)
    xy, _ = world.ego.pose_at(t)
    mats = world.ground.lookup(xy[:, 0], xy[:, 1]) & MATERIAL_MASK
    assert np.mean(mats == ROAD) > 0.99
    speed = np.linalg.norm(np.diff(xy, axis=0), axis=1) / 0.1
    assert speed.min() > 4.9 and speed.max() < 12.1


def test_bad_seed():
    with pytest.raises(InputError, match="seed"):
        generate_world(-1)
