"""The paper's traced runs (Tables 1, 2, 3, 5) on robots/planar3r.urdf and paths/paper_line.csv.

The tables print q, Z2 and z to four decimals; we compare to 3e-4 in q and 5e-4 in z. Paper slips we do
not fit to: Table 5 prints Z2 = (0.6802, 1.3867) at step 2 and (0.6784, 1.7412) at step 3 -- the second
components are copied from neighbouring cells (z at step 3 and Table 2's Z2 at step 3); the method gives
1.3900 and 1.3867, the values the same rows print for z. Step 1's Z2 depends on the unrounded start of
the paper (its start is 2e-3 off the path), so rows are compared from step 2 on.
"""

import numpy as np
import pytest

from kinsmooth import TrackStatus, track

# step: (t, q1, q2, q3, Z2_1, Z2_2, z1, z2)
TABLE1 = {
    2: (3.2990, 0.8032, 0.7814, -0.5946, 1.1284, 2.1987, 1.1284, 2.1987),
    3: (3.2985, 0.8028, 0.7824, -0.5947, 1.1247, 2.1920, 1.1247, 2.1920),
    50: (3.2750, 0.7844, 0.8290, -0.6000, 0.9727, 1.9163, 0.9727, 1.9163),
    100: (3.2500, 0.7660, 0.8754, -0.6039, 0.8475, 1.6883, 0.8475, 1.6883),
    150: (3.2250, 0.7485, 0.9192, -0.6065, 0.7487, 1.5076, 0.7487, 1.5076),
    200: (3.2000, 0.7320, 0.9606, -0.6081, 0.6691, 1.3613, 0.6691, 1.3613),
    250: (3.1750, 0.7161, 1.0000, -0.6088, 0.6036, 1.2406, 0.6036, 1.2406),
    300: (3.1500, 0.7009, 1.0376, -0.6089, 0.5489, 1.1395, 0.5489, 1.1395),
    313: (3.1435, 0.6971, 1.0471, -0.6088, 0.5361, 1.1159, 0.5361, 1.1159),
    314: (3.1430, 0.6968, 1.0478, -0.6088, 0.5352, 1.1141, 0.5352, 1.1141),
}
TABLE2 = {
    2: (3.2990, 0.8511, 0.2168, 0.8090, 0.8937, 1.7457, 0.8937, 1.7457),
    3: (3.2985, 0.8508, 0.2174, 0.8097, 0.8912, 1.7412, 0.8912, 1.7412),
    50: (3.2750, 0.8360, 0.2465, 0.8408, 0.7898, 1.5555, 0.7898, 1.5555),
    100: (3.2500, 0.8210, 0.2763, 0.8717, 0.7048, 1.3991, 0.7048, 1.3991),
    150: (3.2250, 0.8069, 0.3051, 0.9006, 0.6366, 1.2731, 0.6366, 1.2731),
    200: (3.2000, 0.7935, 0.3330, 0.9278, 0.5808, 1.1696, 0.5808, 1.1696),
    250: (3.1750, 0.7807, 0.3602, 0.9535, 0.5343, 1.0830, 0.5343, 1.0830),
    300: (3.1500, 0.7685, 0.3867, 0.9780, 0.4951, 1.0096, 0.4951, 1.0096),
    350: (3.1250, 0.7568, 0.4126, 1.0014, 0.4615, 0.9466, 0.4615, 0.9466),
    355: (3.1225, 0.7556, 0.4152, 1.0037, 0.4585, 0.9408, 0.4585, 0.9408),
}
TABLE5 = {
    2: (3.2990, 0.7608, 0.6004, 0.2241, 0.6802, 1.3900, 0.6802, 1.3900),
    3: (3.2985, 0.7604, 0.6011, 0.2245, 0.6784, 1.3867, 0.6784, 1.3867),
    50: (3.2750, 0.7445, 0.6343, 0.2405, 0.6049, 1.2490, 0.6049, 1.2490),
    100: (3.2500, 0.7285, 0.6678, 0.2567, 0.5421, 1.1308, 0.5421, 1.1308),
    150: (3.2250, 0.7133, 0.6997, 0.2722, 0.4909, 1.0342, 0.4909, 1.0342),
    200: (3.2000, 0.6988, 0.7304, 0.2870, 0.4484, 0.9536, 0.4484, 0.9536),
    250: (3.1750, 0.6849, 0.7598, 0.3013, 0.4125, 0.8855, 0.4125, 0.8855),
    300: (3.1500, 0.6716, 0.7882, 0.3151, 0.3819, 0.8271, 0.3819, 0.8271),
    350: (3.1250, 0.6588, 0.8157, 0.3284, 0.3554, 0.7764, 0.3554, 0.7764),
    355: (3.1225, 0.6576, 0.8184, 0.3297, 0.3530, 0.7717, 0.3530, 0.7717),
}
START1, START2, START5 = [0.8030, 0.7816, -0.5946], [0.8516, 0.2157, 0.8078], [0.7615, 0.5989, 0.2234]


def assert_rows(result, table):
    for step, (t, *rest) in table.items():
        q, Z2, z = np.array(rest[:3]), np.array(rest[3:5]), np.array(rest[5:])
        assert result.t[step] == pytest.approx(t, abs=1e-12)
        assert np.max(np.abs(result.joints[step] - q)) <= 3e-4, (step, result.joints[step], q)
        assert np.max(np.abs(result.stage_z[step] - Z2)) <= 5e-4, (step, result.stage_z[step], Z2)
        assert np.max(np.abs(result.z[step] - z)) <= 5e-4, (step, result.z[step], z)


def test_table1_stops_at_step_314_with_joint_2_past_its_limit(planar3r, paper_path):
    result = track(planar3r, paper_path, START1, step=0.0005)
    assert result.status is TrackStatus.JOINT_LIMIT
    assert result.steps == 314 and result.event.step == 314
    assert result.event.t == pytest.approx(3.1430, abs=1e-12)
    assert result.event.joint == "joint2" and result.event.joint_index == 1
    assert result.event.q[1] > np.pi / 3
    assert np.max(np.abs(np.array(result.event.q) - [0.6968, 1.0478, -0.6088])) <= 3e-4
    assert np.all(np.abs(result.joints[:-1]) <= np.pi / 3)
    assert_rows(result, TABLE1)
    # the start of the paper (rounded to 4 digits) is off the path; its printed start z is that of Eq. 7
    assert np.max(np.abs(result.z[0] - [1.1276, 2.1970])) <= 5e-4


def test_table2_rows_to_the_intersection_point_c(planar3r, paper_path):
    result = track(planar3r, paper_path, START2, step=0.0005)
    assert_rows(result, TABLE2)
    assert np.max(np.abs(result.z[0] - [0.8982, 1.7536])) <= 5e-4
    assert np.max(np.abs(result.achieved[355] - [3.1225, 5.4083])) <= 1e-4
    # Beyond C, where the paper stops integrating, joint 3 passes pi/3 before B is reached.
    assert result.status is TrackStatus.JOINT_LIMIT and result.event.joint == "joint3"
    assert result.event.t == pytest.approx(3.0725, abs=1e-9)


def test_table3_without_z_correction_same_q_different_z(planar3r, paper_path):
    corrected = track(planar3r, paper_path, START2, step=0.0005)
    plain = track(planar3r, paper_path, START2, step=0.0005, z_correction=False)
    n = min(corrected.steps, plain.steps)
    assert n >= 355
    assert np.max(np.abs(plain.joints[:n + 1] - corrected.joints[:n + 1])) < 1e-5
    # without correction z is the last stage Z2 and oscillates about the corrected value (Table 3)
    assert np.array_equal(plain.z[1:], plain.stage_z[1:])
    dz = np.abs(plain.z[2:n + 1] - corrected.z[2:n + 1]).max(axis=1)
    assert np.median(dz) > 0.1
    for step, q in {50: (0.8360, 0.2465, 0.8408), 355: (0.7556, 0.4152, 1.0037)}.items():
        assert np.max(np.abs(plain.joints[step] - q)) <= 3e-4


def test_table5_optimised_start_reaches_b(planar3r, paper_path):
    result = track(planar3r, paper_path, START5, step=0.0005)
    assert_rows(result, TABLE5)
    assert result.status is TrackStatus.REACHED and result.steps == 800
    assert result.t_stop == 2.9 and result.fraction == 1.0


@pytest.mark.parametrize("start", [START1, START2, START5])
def test_constraint_residual_after_every_step(planar3r, paper_path, start):
    result = track(planar3r, paper_path, start, step=0.0005)
    assert result.max_residual < 1e-9
    assert np.all(result.residual[1:] < 1e-9)
    # the achieved point is the path point after every step
    assert np.max(np.abs(result.achieved[1:] - result.target[1:])) < 1e-9
    assert np.allclose(result.target[:, 1], np.sqrt(3) * result.t, atol=1e-9)
