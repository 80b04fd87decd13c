#!/usr/bin/env python3
"""Unit checks of the numpy reference against foxhunt's own unit tests of the same model (the cone
edges of crates/core/src/sensor/fov.rs, the action order of action.rs, the statistics of
crates/sim/src/stats.rs). Run: python scripts/reference/test_fov_greedy.py (tests/numpy_reference.rs
does)."""

import math
import os
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fov_greedy as ref  # noqa: E402


def region_at(model, rel_deg, heading_deg=0.0):
    """The cone of a point 30 m from a vehicle at the origin, `rel_deg` off its heading."""
    bearing = math.radians(heading_deg + rel_deg)
    pts_n, pts_e = np.array([30.0 * math.cos(bearing)]), np.array([30.0 * math.sin(bearing)])
    pose = np.array([0.0]), np.array([0.0]), np.array([heading_deg])
    front, rear = model.cone_masks(*pose, pts_n, pts_e)
    return "front" if front[0, 0] else ("rear" if rear[0, 0] else "between")


class Cones(unittest.TestCase):
    def setUp(self):
        self.model = ref.Model()

    def test_edges_as_foxhunts_cone_edges_test(self):
        eps = 1e-7
        for rel, expected in [
            (0.0, "front"),
            (60.0 - eps, "front"),
            (60.0 + eps, "between"),
            (-60.0 + eps, "front"),
            (-60.0 - eps, "between"),
            (120.0 - eps, "between"),
            (120.0 + eps, "rear"),
            (180.0, "rear"),
            (-120.0 - eps, "rear"),
        ]:
            self.assertEqual(region_at(self.model, rel), expected, f"rel {rel}")

    def test_cones_follow_the_heading_across_north(self):
        for heading in [-179.999, -90.0, 0.0, 179.999, 180.0, 359.0]:
            for rel in [-170.0, -100.0, -50.0, 0.0, 50.0, 100.0, 170.0, 180.0]:
                r = abs(rel)
                expected = "front" if r <= 60.0 else ("rear" if r >= 120.0 else "between")
                self.assertEqual(region_at(self.model, rel, heading), expected, f"{heading} {rel}")

    def test_the_vehicles_own_position_is_front(self):
        pose = np.array([10.0]), np.array([20.0]), np.array([33.0])
        front, rear = self.model.cone_masks(*pose, np.array([10.0]), np.array([20.0]))
        self.assertTrue(front[0, 0])
        self.assertFalse(rear[0, 0])

    def test_many_poses_at_once_equal_one_at_a_time(self):
        # The 24-candidate path writes into preallocated buffers; it must give what one pose gives.
        m = self.model
        pos_n = 100.0 + m.vel_north
        pos_e = 100.0 + m.vel_east
        heading = ref.wrap_360(37.0 + m.yaw_rate)
        front, rear = m.cone_masks(pos_n, pos_e, heading, m.north_m, m.east_m, out=m.offsets)
        for a in range(len(pos_n)):
            pose = np.array([pos_n[a]]), np.array([pos_e[a]]), np.array([heading[a]])
            f1, r1 = m.cone_masks(*pose, m.north_m, m.east_m)
            np.testing.assert_array_equal(front[a], f1[0])
            np.testing.assert_array_equal(rear[a], r1[0])


class Actions(unittest.TestCase):
    def test_foxhunts_paper_order(self):
        m = ref.Model()
        self.assertEqual(len(m.yaw_rate), 24)
        # Direction-major, clockwise from north; yaw rates ascending within a direction.
        np.testing.assert_array_equal(m.yaw_rate[:3], [-10.0, 0.0, 10.0])
        np.testing.assert_allclose([m.vel_north[0], m.vel_east[0]], [5.0, 0.0], atol=1e-12)
        np.testing.assert_allclose([m.vel_north[6], m.vel_east[6]], [0.0, 5.0], atol=1e-12)
        np.testing.assert_allclose([m.vel_north[21], m.vel_east[21]], [5 / 2**0.5, -5 / 2**0.5])
        self.assertTrue(np.all(np.hypot(m.vel_north, m.vel_east) - 5.0 < 1e-12))


class Information(unittest.TestCase):
    def setUp(self):
        self.model = ref.Model()
        self.pose = np.array([100.0]), np.array([100.0]), np.array([0.0])

    def test_a_belief_all_in_one_cone_tells_nothing(self):
        m = self.model
        front, _ = m.cone_masks(*self.pose, m.north_m, m.east_m)
        mass = front[0] / front[0].sum()
        self.assertLess(m.information_nats(*self.pose, mass)[0], 1e-12)

    def test_uniform_belief_by_hand(self):
        m = self.model
        mass = np.full(len(m.north_m), 1.0 / len(m.north_m))
        front, rear = m.cone_masks(*self.pose, m.north_m, m.east_m)
        f, r = front[0].mean(), rear[0].mean()
        b = 1.0 - f - r
        mu = ref.MISTAKE_RATE
        p = (1 - mu) * f + mu * r + 0.5 * b
        h = lambda x: -x * math.log(x) - (1 - x) * math.log(1 - x)  # noqa: E731
        expected = h(p) - (f + r) * h(mu) - b * math.log(2)
        self.assertAlmostEqual(m.information_nats(*self.pose, mass)[0], expected, places=12)
        self.assertGreater(expected, 0.0)

    def test_ties_go_to_the_first_action(self):
        m = self.model
        mass = np.full(len(m.north_m), 1.0 / len(m.north_m))
        gains = m.information_nats(100.0 + m.vel_north, 100.0 + m.vel_east, m.yaw_rate % 360, mass)
        chosen = m.choose(100.0, 100.0, 0.0, mass)
        self.assertEqual(chosen, int(np.flatnonzero(gains == gains.max())[0]))


class Hunt(unittest.TestCase):
    def test_a_hunt_ends_located_on_a_whole_number_of_periods(self):
        rng = np.random.default_rng(3)
        t_s, capped, _ = ref.run_trial(ref.Model(), rng)
        self.assertFalse(capped)
        self.assertEqual(t_s, round(t_s))
        self.assertGreaterEqual(t_s, 1.0)


class Statistics(unittest.TestCase):
    def test_as_foxhunts_stats(self):
        s = ref.summarise([4.0, 1.0, 3.0, 2.0], [False] * 4, [True, False, False, False])
        self.assertEqual(s["median_s"], 2.5)
        self.assertEqual(s["p95_s"], 4.0)
        self.assertAlmostEqual(s["stderr_s"], math.sqrt(5.0 / 3.0) / 2.0, places=12)
        self.assertEqual(s["hit_rate"], 0.25)

    def test_what_few_trials_cannot_say_is_none(self):
        none = ref.summarise([], [], [])
        self.assertEqual((none["mean_s"], none["stderr_s"], none["hit_rate"]), (None, None, None))
        one = ref.summarise([3.0], [False], [True])
        self.assertEqual((one["mean_s"], one["stderr_s"]), (3.0, None))


if __name__ == "__main__":
    unittest.main()
