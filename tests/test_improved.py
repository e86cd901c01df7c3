"""The `improved` algorithm (issue 7): stiffness estimate, compensation, calibration, the tracer
on the plain fake and on the MuJoCo workstation against the paper baseline, and the CLI."""

from __future__ import annotations

import json
import numpy as np
import pytest
from shapely.geometry import Point, box

from fakes import FakeWorkstation, operator_start, scored
from forcetrace.arm.kinematics import DEFAULT_GEOMETRY, inverse
from forcetrace.cli import main
from forcetrace.evaluation.metrics import outline_errors_m, probe_centre_path
from forcetrace.improved.algorithm import trace_improved
from forcetrace.improved.calibration import PRIOR_SCALE, calibrate, measured_xy, perturbed
from forcetrace.improved.compensation import ProbeSample, compensate, fit_compliance
from forcetrace.improved.run import calibrate_on, run_improved
from forcetrace.shapes import load_shape, random_shape
from forcetrace.shapes.implied_outline import object_outline
from forcetrace.tracing.runner import run_trace

UNSEEN_SHAPE_SEED = 90731
"""A random shape used nowhere else in the project."""


def _samples(stiffness_local: np.ndarray, rng, *, count: int, noise_n: float) -> list[ProbeSample]:
    """Probe moves against walls of random normals, forces from a known radial-frame stiffness."""
    samples = []
    for _ in range(count):
        theta1 = rng.uniform(-0.3, 0.3)
        phi = rng.uniform(0, 2 * np.pi)
        n = np.array([np.cos(theta1 + phi), np.sin(theta1 + phi)])
        rot = np.array([[np.cos(theta1), -np.sin(theta1)], [np.sin(theta1), np.cos(theta1)]])
        k_base = rot @ stiffness_local @ rot.T
        dn = rng.choice([-1.5e-4, 1.5e-4])
        df = dn * (k_base @ n) + rng.normal(0, noise_n, 2)
        samples.append(ProbeSample(n, dn * n, df, theta1))
    return samples


def test_fit_recovers_a_known_anisotropic_stiffness():
    rng = np.random.default_rng(1)
    k_local = np.array([[6400.0, 300.0], [300.0, 7800.0]])  # N/m, radial/tangential
    fit = fit_compliance(_samples(k_local, rng, count=200, noise_n=0.05))
    c_true = np.linalg.inv(k_local)
    assert fit.c_rr == pytest.approx(c_true[0, 0], rel=0.03)
    assert fit.c_tt == pytest.approx(c_true[1, 1], rel=0.03)
    assert not fit.isotropic


def test_few_samples_give_the_isotropic_stiffness():
    rng = np.random.default_rng(2)
    fit = fit_compliance(_samples(np.diag([5000.0, 5000.0]), rng, count=6, noise_n=0.02))
    assert fit.isotropic
    assert 1.0 / fit.c_rr == pytest.approx(5000.0, rel=0.05)


def test_compensation_moves_points_back_by_the_deflection_and_outline_is_inside():
    square = box(0.28, -0.02, 0.32, 0.02)
    path = np.asarray(probe_centre_path(square, 0.003).coords)[:-1]
    normals = path - np.array([0.30, 0.0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    f = -3.0 * normals  # 3 N on the object, pointing into it
    fit = fit_compliance(_samples(np.diag([6000.0, 6000.0]), np.random.default_rng(3), count=40, noise_n=0.0))
    theta1 = np.arctan2(path[:, 1], path[:, 0])
    recorded = path + f / 6000.0  # the rigid set point is beyond the ball by C F
    fixed = compensate(recorded, f, fit)
    assert np.max(np.linalg.norm(fixed - path, axis=1)) < 1e-6
    outline = object_outline(fixed, 0.003)
    assert np.max(outline_errors_m(outline, square)) < 5e-5


def test_fake_workstation_stiffness_and_compensated_contour():
    """The plain fake: exact kinematics, a 5 N/mm isotropic contact spring."""
    outline = Point(0.30, 0.0).buffer(0.02, quad_segs=64)
    ws = FakeWorkstation(outline, k_n_per_m=5000.0)
    approach = operator_start(outline, 0.003)
    reads, read = [], ws.arm.joints
    ws.arm.joints = lambda: reads.append(1) or read()
    result = trace_improved(ws.arm, ws.sensor, ws.clock, start_xy_m=approach.start_xy_m,
                            approach_dir_xy=approach.direction_xy, geometry=DEFAULT_GEOMETRY)
    assert result.contour.status == "complete"
    # the joint reading is the completed set point's echo: verified at contact and every 25th point
    assert len(reads) <= len(result.contour) / 10 and not result.events["fault:joint_echo"]
    # set points are quantised to controller units (~0.02-0.05 mm at the tip, on 0.15 mm probes)
    k_rr, k_tt = 1.0 / result.compliance.c_rr, 1.0 / result.compliance.c_tt
    assert (k_rr + k_tt) / 2 == pytest.approx(5000.0, rel=0.05)
    assert k_rr == pytest.approx(5000.0, rel=0.1) and k_tt == pytest.approx(5000.0, rel=0.1)
    path = probe_centre_path(outline, 0.003)
    raw = np.array([path.distance(Point(p)) for p in result.contour.p_base_m[:, :2]])
    fixed = np.array([path.distance(Point(p)) for p in result.compensated.p_base_m[:, :2]])
    assert np.sqrt(np.mean(raw**2)) > 0.3e-3  # the uncompensated contour shrinks by F / k
    assert np.sqrt(np.mean(fixed**2)) < 0.06e-3  # a tenth of the shrink


def _synthetic_reference(true_geometry, outline, *, radius_m=0.003, n=400):
    """Sensor angles of an arm with true_geometry whose tip runs exactly round the probe path."""
    path = probe_centre_path(outline, radius_m)
    xy = np.asarray([path.interpolate(s, normalized=True).coords[0] for s in np.linspace(0, 1, n)])
    p = np.column_stack([xy, np.full(n, 0.02)])
    units = true_geometry.to_controller(inverse(p, true_geometry))
    return DEFAULT_GEOMETRY.from_controller(units)


def test_calibration_recovers_injected_errors_over_the_traced_patch():
    injected = np.array([0.00015, -0.0001, 2.5, -2.0, 1.5, 0.0002, -0.0002])
    true = perturbed(DEFAULT_GEOMETRY, injected)
    reference = box(0.275, -0.025, 0.325, 0.025)
    q = _synthetic_reference(true, reference)
    fit = calibrate(q, np.zeros((len(q), 2)), outline_base=reference, probe_radius_m=0.003,
                    nominal=DEFAULT_GEOMETRY)
    assert fit.residual_before_mm > 0.1
    assert fit.residual_mm < 0.02
    assert fit.x[2] == pytest.approx(injected[2], abs=0.3)  # waist zero: the patch's y shift
    other = Point(0.30, 0.004).buffer(0.022)  # a different shape on the same patch
    q_other = _synthetic_reference(true, other)
    truth = measured_xy(q_other, DEFAULT_GEOMETRY, true)
    nominal_error = np.linalg.norm(measured_xy(q_other, DEFAULT_GEOMETRY, DEFAULT_GEOMETRY) - truth, axis=1)
    fitted_error = np.linalg.norm(measured_xy(q_other, DEFAULT_GEOMETRY, fit.gear_trains) - truth, axis=1)
    assert np.max(nominal_error) > 0.1e-3
    # 0.045 mm: the synthetic sensor angles are whole counts off the path by up to half a count
    # (0.025 mm rms), a structured error the fitted waist and elbow eccentricity partly follow
    assert np.max(fitted_error) < 0.045e-3
    assert np.all(np.abs(fit.x) < 4 * PRIOR_SCALE)


@pytest.mark.slow
def test_improved_beats_the_paper_baseline_on_an_unseen_shape_after_calibration():
    from forcetrace.sim import Workstation

    seed, reference = 2, load_shape("square")
    with Workstation.from_profile("paper", shape=reference, seed=seed) as ws:
        fit, _ = calibrate_on(ws, reference)
    shape = random_shape(np.random.default_rng(UNSEEN_SHAPE_SEED))
    runs = {}
    for name in ("paper", "improved"):
        with Workstation.from_profile("paper", shape=shape, seed=seed) as ws:
            outline = shape.placed(ws.table_origin_m)
            approach = operator_start(outline, ws.probe_radius_m)
            kwargs = dict(probe_radius_m=ws.probe_radius_m, approach=approach,
                          geometry=ws.nominal_geometry)
            if name == "paper":
                outcome = run_trace(ws.arm, ws.sensor, ws.clock, **kwargs)
            else:
                outcome = run_improved(ws.arm, ws.sensor, ws.clock, calibration=fit.gear_trains, **kwargs)
            runs[name] = scored(outcome, outline, ws.probe_radius_m).metrics
    paper, improved = runs["paper"], runs["improved"]
    assert improved["closed"] and improved["jams"] == 0
    assert improved["rms_error_mm"] <= 0.25
    assert improved["max_error_mm"] <= 1.0
    assert improved["rms_error_mm"] < paper["rms_error_mm"]
    assert improved["sim_time_s"] <= 0.7 * paper["sim_time_s"]
    assert improved["outline_rms_error_mm"] <= 0.25


@pytest.mark.slow
def test_calibrate_command_stores_a_calibration_that_trace_improved_uses(tmp_path, capsys):
    db = str(tmp_path / "parts.db")
    assert main(["calibrate", "--shape", "square", "--profile", "paper", "--seed", "3",
                 "--db", db, "--json"]) == 0
    stored = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert stored["arm_key"] == "sim:paper:3:nnk@8fd38b30944c" and stored["residual_mm"] < stored["residual_before_mm"]
    assert main(["trace", "--shape", "circle", "--profile", "paper", "--seed", "3",
                 "--algorithm", "improved", "--db", db, "--json"]) == 0
    traced = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert traced["calibration_id"] == stored["calibration_id"]
    assert traced["closed"] and traced["rms_error_mm"] < 0.25
    assert main(["trace", "--shape", "circle", "--profile", "paper", "--seed", "4",
                 "--algorithm", "improved", "--db", db, "--json"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["calibration_id"] is None


@pytest.mark.slow
def test_calibrating_at_several_places_holds_parts_far_from_the_table_centre(tmp_path, capsys):
    """The square at the centre alone pins the arm's radial error at two radii; at the three
    places of REFERENCE_PLACES (turned 45 degrees, toward and away from the base) it holds a
    part 30 mm off the centre (an L-notch at 0.03,-0.02,52 on arm 11, paper profile) within
    0.03 mm rms, where the centre square leaves it over 0.05 mm (0.072 when measured)."""
    from forcetrace.improved.run import REFERENCE_PLACES

    common = ["--profile", "paper", "--seed", "11"]
    far = ["trace", "--shape", "l-notch", "--place", "0.03,-0.02,52", *common, "--algorithm", "improved", "--json"]
    results = {}
    for label, places in (("centre", ["0,0,0"]), ("three", list(REFERENCE_PLACES))):
        db = str(tmp_path / f"{label}.db")
        assert main(["calibrate", "--shape", "square", *[f"--place={p}" for p in places], *common,
                     "--db", db, "--json", "--quiet"]) == 0
        stored = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert stored["reference_places"] == places
        assert main([*far, "--db", db, "--quiet"]) == 0
        results[label] = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert results[label]["calibration_id"] == stored["calibration_id"] and results[label]["closed"]
    assert results["three"]["rms_error_mm"] <= 0.03 < 0.05 < results["centre"]["rms_error_mm"]
    # the shoulder's and wrist pitch's gears are fitted only from several places
    assert "eccentricity2_cos_counts" in stored and "eccentricity4_sin_counts" in stored


def test_several_places_need_the_improved_reference_traces(tmp_path, capsys):
    code = main(["calibrate", "--shape", "square", "--place", "0,0,0", "--place", "0,0,45",
                 "--algorithm", "paper", "--db", str(tmp_path / "x.db")])
    assert code == 2
    assert "several --place need --algorithm improved" in capsys.readouterr().err


def _reference_at_forces(true_geometry, outline, c_local, forces_n, rng, *, radius_m=0.003, n=300):
    """Sensor angles and forces of an arm with true_geometry commanded with the NOMINAL geometry
    (so its wrist is not level), its ball on the probe path, the set point beyond it by C F."""
    from forcetrace.improved.calibration import tip_xy
    from forcetrace.improved.compensation import Compliance

    path = probe_centre_path(outline, radius_m)
    ball = np.asarray([path.interpolate(s, normalized=True).coords[0] for s in np.linspace(0, 1, n)])
    outward = ball - np.asarray(outline.centroid.coords[0])
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    compliance = Compliance(*c_local)
    q_all, f_all = [], []
    for f_mag in forces_n:
        f = -f_mag * outward
        target = ball + np.einsum("nij,nj->ni", compliance.matrix_base(np.arctan2(ball[:, 1], ball[:, 0])), f)
        cmd = target.copy()
        for _ in range(3):  # set points that put the true rigid-arm tip at target
            units = DEFAULT_GEOMETRY.to_controller(inverse(np.column_stack([cmd, np.full(n, 0.02)]), DEFAULT_GEOMETRY))
            cmd += target - tip_xy(true_geometry.from_controller(units), true_geometry)
        q_all.append(DEFAULT_GEOMETRY.from_controller(units))
        f_all.append(f + rng.normal(0.0, 0.07, f.shape))
    return np.vstack(q_all), np.vstack(f_all)


def test_two_force_calibration_separates_compliance_and_levels_the_wrist():
    """Reference at 8 and 13 oz: the compliance comes out right (not mimicked by l2/l3), and the
    wrist tilt the nominal commands had (zero errors of joints 2-4) does not leak into the
    geometry: calibrated commands on another shape put the tip where asked."""
    from dataclasses import replace

    from forcetrace.improved.calibration import (calibrate_with_compliance, command_q,
                                                 compliance_from_parameters, tip_xy)
    from forcetrace.improved.compensation import Compliance

    zeros = np.asarray(DEFAULT_GEOMETRY.zero_units, float) + np.array([1.0, -3.0, 4.0, 2.0, 0.0])
    true = replace(perturbed(DEFAULT_GEOMETRY, np.array([0.0001, -0.0001, 0, 0, 0, 0.0001, 0])),
                   zero_units=tuple(zeros))
    c_true = (0.150e-3, -0.002e-3, 0.131e-3)  # m/N, radial frame
    reference = box(0.275, -0.025, 0.325, 0.025)
    q, f = _reference_at_forces(true, reference, c_true, (2.2, 3.6), np.random.default_rng(5))
    prior = Compliance(0.17e-3, 0.02e-3, 0.15e-3)  # a probe estimate 10-15 % too soft
    fit = calibrate_with_compliance(q, f, outline_base=reference, probe_radius_m=0.003,
                                    nominal=DEFAULT_GEOMETRY, prior=prior)
    assert fit.residual_before_mm > 0.15 and fit.residual_mm < 0.035  # force noise, rounding
    # 4 %: the reference's whole-count set points are 0.024 mm rms off their targets, a
    # structured error the backlash, eccentricity and radius terms partly take up
    assert fit.compliance.c_rr == pytest.approx(c_true[0], rel=0.04)
    assert fit.compliance.c_tt == pytest.approx(c_true[2], rel=0.04)
    assert 0 < fit.sigma["c_rr"] < 0.02 * c_true[0]
    stored = json.loads(json.dumps(fit.parameters()))
    assert compliance_from_parameters(stored).c_rr == pytest.approx(fit.compliance.c_rr)
    circle = np.asarray(Point(0.30, 0.003).buffer(0.026).exterior.coords)
    p = np.column_stack([circle, np.full(len(circle), 0.02)])
    def landed(g):
        units = DEFAULT_GEOMETRY.to_controller(command_q(p, DEFAULT_GEOMETRY, g))
        return np.linalg.norm(tip_xy(true.from_controller(units), true) - circle, axis=1)
    rounding = np.sqrt(np.mean(landed(true) ** 2))  # set points are whole controller units
    assert np.sqrt(np.mean(landed(DEFAULT_GEOMETRY) ** 2)) > 0.1e-3
    # the reference's set points are whole counts (0.024 mm rms off their targets, a structured
    # error the fitted eccentricity and backlash partly follow): within 0.05 mm of that floor
    assert np.sqrt(np.mean(landed(fit.gear_trains) ** 2)) < rounding + 0.05e-3


def test_corner_watch_relaxes_the_bound_only_on_convex_and_straight_stretches():
    from forcetrace.improved.adaptive import AdaptiveStep, concave_bound_m
    from forcetrace.units import ozf_to_newtons

    step = AdaptiveStep(0.0002, 0.0012, np.radians(8.0), np.radians(3.0), 1.3, 0.7,
                        float(ozf_to_newtons(19.5)), f_bound_relaxed_n=float(ozf_to_newtons(25.0)))
    k = np.diag([6500.0, 7600.0])
    f, t = np.array([2.78, 0.0]), np.array([0.0, 1.0])
    tight = concave_bound_m(f, t, k, float(ozf_to_newtons(19.5)))
    assert step.bound_n() == pytest.approx(ozf_to_newtons(19.5))  # just after contact
    for _ in range(6):  # a gently convex stretch: 1 deg per 0.8 mm
        step.observe(np.radians(1.0), 0.0008)
    assert not step.corners.likely()
    grown = [step.next_m(f, t, k) for _ in range(10)][-1]  # grows by 1.3 a step
    assert grown > 1.2 * tight  # about 0.8 mm against 0.61
    for _ in range(4):  # the normal turns the concave way (path radius 20 mm): seen in 4 steps
        step.observe(-0.0008 / 0.02, 0.0008)
    assert step.corners.likely() and step.bound_n() == pytest.approx(ozf_to_newtons(19.5))
    step.shrink()  # a loss or a spike: likely again, whatever the trend
    assert step.corners.likely()


def test_echo_arm_reads_only_to_verify_and_stops_trusting_a_wrong_echo():
    from forcetrace.improved.echo import EchoArm

    class Arm:
        def __init__(self):
            self.q, self.reads, self.offset = np.zeros(5), 0, np.zeros(5)
        def move(self, q):
            self.q = DEFAULT_GEOMETRY.from_controller(DEFAULT_GEOMETRY.to_controller(q))
        def joints(self):
            self.reads += 1
            return self.q + self.offset
        def reset(self):
            pass

    inner = Arm()
    arm = EchoArm(inner, DEFAULT_GEOMETRY, verify_every=10)
    q = inverse(np.array([0.30, 0.01, 0.02]), DEFAULT_GEOMETRY)
    for i in range(30):
        arm.move(q + 1e-5 * i)
        assert np.allclose(arm.reading(), inner.q, atol=1e-12)
    assert inner.reads == 3  # one in ten
    arm.reading(verify=True)
    assert inner.reads == 4 and arm.trusted
    inner.offset = np.array([0.0, 3.0 / DEFAULT_GEOMETRY.units_per_rad[1], 0, 0, 0])  # 3 counts off
    arm.move(q)
    arm.reading(verify=True)
    assert not arm.trusted and arm.mismatches == 1
    before = inner.reads
    arm.move(q)
    arm.reading()
    assert inner.reads == before + 1  # no echo once it was found wrong
    arm.reset()
    arm.move(q)


def test_setup_paths_respect_the_envelope_step():
    from forcetrace.arm.kinematics import forward
    from forcetrace.improved.setup import long_joint_path, long_line_path
    from forcetrace.safety.envelope import DEFAULT_ENVELOPE, check_set_point

    q_safe = inverse(np.array([0.22, 0.0, 0.09]), DEFAULT_GEOMETRY)
    path = long_joint_path(np.zeros(5), q_safe, DEFAULT_GEOMETRY)
    assert np.allclose(path[-1], q_safe) and len(path) <= 7  # the baseline's 5 deg steps: 24
    tips = forward(np.vstack([np.zeros(5), path]), DEFAULT_GEOMETRY)
    chords = np.linalg.norm(np.diff(tips, axis=0), axis=1)
    assert np.all(chords <= 0.036 + 1e-9) and np.all(chords[:-1] > 0.035)  # each as long as allowed
    previous = np.zeros(5)
    for q in path:
        check_set_point(DEFAULT_ENVELOPE, q, previous, geometry=DEFAULT_GEOMETRY)
        previous = q
    line = long_line_path(np.array([0.22, 0.0, 0.09]), np.array([0.264, 0.0, 0.09]))
    assert len(line) == 2 and np.allclose(line[-1], [0.264, 0.0, 0.09])
    assert np.max(np.linalg.norm(np.diff(forward(inverse(line, DEFAULT_GEOMETRY), DEFAULT_GEOMETRY), axis=0), axis=1)) <= 0.036


def _whole_count_reference(gears, outline, *, radius_m=0.003, n=400):
    """Sensor angles of an arm with true gear trains `gears` (`forcetrace.sim.parametric`)
    commanded in whole counts by the nominal geometry round the probe path, and the deflection
    that puts its ball on the path (what a contact does: the true tip minus the path point)."""
    from forcetrace.improved.calibration import tip_xy

    path = probe_centre_path(outline, radius_m)
    xy = np.asarray([path.interpolate(s, normalized=True).coords[0] for s in np.linspace(0, 1, n)])
    units = DEFAULT_GEOMETRY.to_controller(inverse(np.column_stack([xy, np.full(n, 0.02)]), DEFAULT_GEOMETRY))
    tip = tip_xy(np.array([gears.output_rad(u) for u in units]), gears.geometry)
    return DEFAULT_GEOMETRY.from_controller(units), tip - xy, tip


def test_calibration_recovers_known_gear_eccentricity_of_waist_and_elbow():
    """A simulated arm's gear trains with known eccentricities (2.5 units at the waist, 1.8 at
    the elbow, and shoulder and wrist ones the fit leaves alone): the fitted cosine and sine
    amplitudes of the waist and elbow within 0.3 units (a tenth of the error's size), and the
    positions of another part on the patch within 0.015 mm of the truth."""
    from forcetrace.improved.calibration import ONE_PLACE_ECCENTRIC_JOINTS
    from forcetrace.improved.parameters import NNK_ECCENTRIC_STAGE_TURNS
    from forcetrace.sim.parametric import Transmission

    geometry = perturbed(DEFAULT_GEOMETRY, np.array([0.00015, -0.0001, 2.5, -2.0, 1.5, 0.0002, -0.0002]))
    amplitude_units = np.array([2.5, 0.4, 1.8, 0.3, 0.0])
    phase = np.array([0.7, 2.0, -1.0, 0.4, 0.0])
    gears = Transmission(geometry, amplitude_rad=tuple(amplitude_units / np.asarray(geometry.units_per_rad)),
                         turns=NNK_ECCENTRIC_STAGE_TURNS, phase_rad=tuple(phase))
    reference = box(0.275, -0.025, 0.325, 0.025)
    q, deflection, _ = _whole_count_reference(gears, reference)
    fit = calibrate(q, deflection, outline_base=reference, probe_radius_m=0.003, nominal=DEFAULT_GEOMETRY)
    # the simulator's A sin(n theta + phase) [rad] is a cos + b sin with a = A sin(phase),
    # b = A cos(phase), in counts of the joint's signed gear ratio
    signed = amplitude_units * np.asarray(DEFAULT_GEOMETRY.direction)
    for j in ONE_PLACE_ECCENTRIC_JOINTS:
        assert fit.eccentricity.cos_units[j] == pytest.approx(signed[j] * np.sin(phase[j]), abs=0.3)
        assert fit.eccentricity.sin_units[j] == pytest.approx(signed[j] * np.cos(phase[j]), abs=0.3)
    other = Point(0.30, 0.004).buffer(0.024)
    q_other, _, tip = _whole_count_reference(gears, other)
    error = np.linalg.norm(measured_xy(q_other, DEFAULT_GEOMETRY, fit.gear_trains) - tip, axis=1)
    without = np.linalg.norm(measured_xy(q_other, DEFAULT_GEOMETRY, fit.geometry) - tip, axis=1)
    assert np.sqrt(np.mean(error ** 2)) < 0.015e-3 < np.sqrt(np.mean(without ** 2))


def test_calibrated_commands_invert_the_eccentricity():
    """command_q through gear trains with eccentricity puts the true tip where asked, to the
    whole-count rounding (0.03 mm rms), where the bare geometry misses by the eccentricity
    (3 counts at the waist: about 0.15 mm)."""
    from forcetrace.improved.calibration import command_q, tip_xy
    from forcetrace.improved.gear_trains import Eccentricity, GearTrains

    gears = GearTrains(DEFAULT_GEOMETRY, Eccentricity(cos_units=(3.0, 0.0, -2.0, 0.0, 0.0),
                                                      sin_units=(-1.0, 0.0, 2.5, 0.0, 0.0)))
    circle = np.asarray(Point(0.30, 0.0).buffer(0.03).exterior.coords)
    p = np.column_stack([circle, np.full(len(circle), 0.02)])

    def landed(model) -> np.ndarray:
        units = DEFAULT_GEOMETRY.to_controller(command_q(p, DEFAULT_GEOMETRY, model))
        return np.linalg.norm(tip_xy(gears.output_rad(units), DEFAULT_GEOMETRY) - circle, axis=1)

    rms = lambda e: float(np.sqrt(np.mean(e ** 2)))  # noqa: E731
    assert rms(landed(gears)) < 0.03e-3 and rms(landed(DEFAULT_GEOMETRY)) > 0.08e-3
    units = gears.encoder_units(inverse(p, DEFAULT_GEOMETRY), rounded=False)
    assert np.max(np.abs(gears.output_rad(units) - inverse(p, DEFAULT_GEOMETRY))) < 1e-10  # rad


def test_the_nnk_gear_train_turns_are_the_simulated_arms():
    """The calibration's design data (the NNK manual's gear train) and the simulator's stages
    cannot drift apart."""
    from forcetrace.improved.parameters import NNK_ECCENTRIC_STAGE_TURNS
    from forcetrace.sim.profile import IDEAL, PAPER

    assert NNK_ECCENTRIC_STAGE_TURNS == PAPER.eccentric_stage_turns == IDEAL.eccentric_stage_turns


def test_stored_calibration_round_trips_eccentricity_and_backlash_and_older_ones_load_zeros():
    from forcetrace.improved.calibration import (Calibration, compliance_from_parameters,
                                                 gear_trains_from_parameters)
    from forcetrace.improved.compensation import Compliance
    from forcetrace.improved.gear_trains import Eccentricity

    fit = Calibration(geometry=perturbed(DEFAULT_GEOMETRY, np.array([1e-4, 0, 1.0, 0, 0, 0, 0])),
                      x=np.zeros(7), residual_mm=0.02, residual_before_mm=0.3, points=100, iterations=5,
                      compliance=Compliance(3.4e-4, 1e-6, 1.5e-4, backlash_m=4.5e-5,
                                            c_rr_per_m=-1.8e-4, c_tt_per_m=1.3e-4, radius_ref_m=0.301),
                      sigma={"c_rr": 1e-6},
                      eccentricity=Eccentricity(cos_units=(1.5, 0.0, -0.7, 0.0, 0.0),
                                                sin_units=(2.0, 0.0, 0.4, 0.0, 0.0)))
    stored = json.loads(json.dumps(fit.parameters()))
    gears = gear_trains_from_parameters(stored, DEFAULT_GEOMETRY)
    assert gears.eccentricity == fit.eccentricity and gears.geometry.l2 == pytest.approx(fit.geometry.l2)
    loaded = compliance_from_parameters(stored)
    assert (loaded.backlash_m, loaded.c_rr_per_m, loaded.c_tt_per_m, loaded.radius_ref_m) == pytest.approx(
        (4.5e-5, -1.8e-4, 1.3e-4, 0.301))
    older = {k: v for k, v in stored.items() if k != "eccentricity"}
    older["compliance"] = {k: v for k, v in stored["compliance"].items()
                           if k in ("c_rr_mm_per_n", "c_rt_mm_per_n", "c_tt_mm_per_n", "samples")}
    assert gear_trains_from_parameters(older, DEFAULT_GEOMETRY).eccentricity == Eccentricity()
    loaded = compliance_from_parameters(older)
    assert (loaded.backlash_m, loaded.c_rr_per_m, loaded.c_tt_per_m) == (0.0, 0.0, 0.0)


def test_compensation_removes_the_backlash_on_the_side_the_radial_force_points():
    from forcetrace.improved.compensation import Compliance

    compliance = Compliance(3.4e-4, 0.0, 1.5e-4, backlash_m=4e-5, c_rr_per_m=-2e-4, radius_ref_m=0.30)
    p = np.array([[0.30, 0.0], [0.30, 0.0], [0.30, 0.0], [0.35, 0.0]])
    f = np.array([[2.5, 0.0], [-2.5, 0.0], [0.0, 2.5], [2.5, 0.0]])  # out, in, across, out further
    moved = compensate(p, f, compliance) - p
    assert moved[0, 0] == pytest.approx(-(3.4e-4 * 2.5 + 4e-5), rel=1e-3)
    assert moved[1, 0] == pytest.approx(3.4e-4 * 2.5 + 4e-5, rel=1e-3)
    assert moved[2] == pytest.approx([0.0, -1.5e-4 * 2.5], abs=1e-9)  # no radial force: no play
    assert moved[3, 0] == pytest.approx(-((3.4e-4 - 2e-4 * 0.05) * 2.5 + 4e-5), rel=1e-3)  # C(r)


def test_concave_step_keeps_a_wedged_ball_under_the_bound_with_its_correction():
    from forcetrace.improved.adaptive import concave_step_m, wedge_force_n
    from forcetrace.improved.regulation import Press
    from forcetrace.units import ozf_to_newtons

    k = np.array([[3000.0, 100.0], [100.0, 7000.0]])  # N/m: soft radially (x), stiff across
    n, bound = np.array([0.0, 1.0]), float(ozf_to_newtons(18.4))
    for t in (np.array([1.0, 0.0]), np.array([-1.0, 0.0])):
        for f_oz, press in ((9.5, Press()), (9.5, Press(0.00005, 0.1, 0.0004)),
                            (18.0, Press(-0.0006, 0.0, 0.0004)), (6.0, Press(0.0, 0.0, 0.0004, 300.0))):
            f1 = n * float(ozf_to_newtons(f_oz))
            s = concave_step_m(f1, t, n, k, bound, press)
            assert s > 0.0
            assert wedge_force_n(f1, s * t + press.at(s) * n, k) <= bound * (1 + 1e-6)
            longer = 1.05 * s  # the bound is the longest such step, not just a safe one
            assert wedge_force_n(f1, longer * t + press.at(longer) * n, k) > bound
    # along the soft direction the step is about k_stiff / k_soft times longer than across it
    across = concave_step_m(np.array([float(ozf_to_newtons(9.5)), 0.0]), n, np.array([1.0, 0.0]), k, bound)
    along = concave_step_m(n * float(ozf_to_newtons(9.5)), np.array([1.0, 0.0]), n, k, bound)
    assert along > 2.0 * across


def test_convex_step_keeps_the_force_above_the_drop_on_the_tightest_arc():
    from forcetrace.improved.adaptive import convex_step_m
    from forcetrace.improved.regulation import Press

    k_n, radius, f, keep = 7000.0, 0.0026, 2.6, 1.8
    s = convex_step_m(f, keep, k_n, radius)
    assert f + k_n * (0.0 - s**2 / (2 * radius)) == pytest.approx(keep, rel=1e-6)
    followed = convex_step_m(f, keep, k_n, radius, Press(curvature_per_m=0.5 / radius))
    assert followed == pytest.approx(s * np.sqrt(2.0), rel=1e-6)  # half the arc followed
    assert convex_step_m(f, keep, k_n, radius, Press(curvature_per_m=1.0 / radius)) == np.inf
    assert convex_step_m(1.5, keep, k_n, radius) == 0.0


def test_stiffness_factor_is_raised_by_a_step_that_pushed_back_harder_than_identified():
    from forcetrace.improved.adaptive import AdaptiveStep

    step = AdaptiveStep(0.0002, 0.0012, np.radians(20.0), np.radians(3.0), 1.3, 0.7, 5.3,
                        stiffness_factor=1.25)
    step.observe_stiffness(np.array([0.5, 0.2]), np.array([3.0, 0.0]))  # sliding: less than K d
    assert step.stiffness_factor == 1.25
    step.observe_stiffness(np.array([4.2, 0.1]), np.array([3.0, 0.0]))  # wedged, 40 % stiffer
    assert step.stiffness_factor == pytest.approx((np.hypot(4.2, 0.1) - 0.1) / 3.0)
    step.observe_stiffness(np.array([0.3, 0.0]), np.array([0.2, 0.0]))  # too small to judge
    assert step.stiffness_factor < 1.4


def test_no_stiffness_is_learnt_while_the_step_grows_back_after_a_contact_loss():
    """After a loss the gears' play is taken up again over the first steps: their force change
    is not the stiffness's, so the factor waits until the step limit has grown back."""
    from forcetrace.improved.adaptive import AdaptiveStep

    step = AdaptiveStep(0.0002, 0.0012, np.radians(20.0), np.radians(3.0), 1.3, 0.7, 5.3,
                        stiffness_factor=1.15)
    step.shrink()
    step.observe_stiffness(np.array([4.2, 0.0]), np.array([3.0, 0.0]))
    assert step.stiffness_factor == 1.15
    tangent, k = np.array([0.0, 1.0]), np.diag([3000.0, 7000.0])
    while step.ramp_m is not None:
        step.next_m(np.array([2.6, 0.0]), tangent, k)
    step.observe_stiffness(np.array([4.2, 0.0]), np.array([3.0, 0.0]))
    assert step.stiffness_factor == pytest.approx((4.2 - 0.1) / 3.0)


def test_a_regained_contact_is_bounded_for_the_gears_play():
    """The regain's bisected steps leave room for the play 2b along the radius that a free
    arm may have let go: |K 2b e_r|, none without a calibrated backlash."""
    from types import SimpleNamespace

    from forcetrace.improved.algorithm import BoundedBisection
    from forcetrace.improved.compensation import Compliance

    k = np.diag([3000.0, 7000.0])
    tracer = SimpleNamespace(p_xy=np.array([0.0, 0.30]))  # waist at 90 deg: radial is +y
    with_play = BoundedBisection(SimpleNamespace(calibrated_compliance=Compliance(3e-4, 0.0, 1.5e-4, backlash_m=6e-5)), None)
    assert with_play.play_force_n(tracer, k) == pytest.approx(7000.0 * 2 * 6e-5)
    assert BoundedBisection(SimpleNamespace(calibrated_compliance=None), None).play_force_n(tracer, k) == 0.0
