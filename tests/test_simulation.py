"""Simulation: rates, the invalid-state guard, snapshots, pushes and contact queries."""

from __future__ import annotations

import numpy as np
import pytest
from motionnet.physics.control import Controller, ControlTargets
from motionnet.physics.errors import ModelError, SimulationDivergedError
from motionnet.physics.mjcf_build import WorldOptions
from motionnet.physics.simulation import Simulation


def test_rates_and_tick() -> None:
    sim = Simulation.default()
    assert sim.timestep == pytest.approx(1 / 1200)
    assert sim.substeps == 20
    sim.tick()
    assert sim.time == pytest.approx(1 / 60)
    slower = Simulation.default(physics_hz=600.0)
    assert slower.substeps == 10
    with pytest.raises(ModelError, match="whole multiple"):
        Simulation(slower.character, WorldOptions(physics_hz=1000.0))


def test_divergence_names_time_and_dof() -> None:
    sim = Simulation.default()
    sim.step(30)
    dof = sim.index.joint("left_shin").dofs[0]
    sim.data.qvel[dof] = np.nan
    with pytest.raises(SimulationDivergedError) as error:
        sim.step(5)
    assert error.value.dof_name == "left_shin"
    assert error.value.time == pytest.approx(30 / 1200, abs=1e-9)
    assert "left_shin" in str(error.value) and "t=0.0250" in str(error.value)


def test_snapshot_restore_is_bit_exact() -> None:
    sim = Simulation.default()
    sim.controller = Controller(sim, ControlTargets())
    sim.run(0.5)
    saved = sim.snapshot()
    sim.push("torso", (60.0, 0.0, 0.0), 0.1)
    sim.run(0.5)
    first = sim.data.qpos.copy()
    sim.restore(saved)
    sim.push("torso", (60.0, 0.0, 0.0), 0.1)
    sim.run(0.5)
    assert np.array_equal(first, sim.data.qpos)


def test_push_moves_the_character_and_then_ends() -> None:
    sim = Simulation.default()
    sim.controller = Controller(sim, ControlTargets())
    sim.run(0.2)
    before = sim.com_position()
    sim.push("torso", (0.0, 150.0, 0.0), 0.1)
    sim.step(60)
    torso = sim.index.body_id("torso")
    assert sim.data.xfrc_applied[torso, 1] == pytest.approx(150.0)
    sim.step(120)
    assert sim.data.xfrc_applied[torso, 1] == 0.0
    assert sim.com_velocity()[1] > 0.05 or sim.com_position()[1] - before[1] > 0.005
    with pytest.raises(ModelError, match="no body 'tail'"):
        sim.push("tail", (1.0, 0.0, 0.0), 0.1)
    with pytest.raises(ValueError, match="duration"):
        sim.push("torso", (1.0, 0.0, 0.0), 0.0)


def test_contacts_carry_the_weight_on_the_feet() -> None:
    sim = Simulation.default()
    sim.controller = Controller(sim, ControlTargets())
    sim.run(1.0)
    forces = sim.foot_forces()
    weight = 70.0 * 9.81
    assert sum(forces.values()) == pytest.approx(weight, rel=0.02)
    assert {c.body for c in sim.contacts()} == {"left_foot", "right_foot"}
    assert not sim.bad_contact()
    assert not sim.has_fallen()


def test_no_external_force_holds_the_character_up() -> None:
    """Only joint torques and the ground act: root DOFs of qfrc_applied stay zero."""
    sim = Simulation.default()
    sim.controller = Controller(sim, ControlTargets())
    for _ in range(30):
        sim.tick()
        assert np.all(sim.data.qfrc_applied[:6] == 0.0)
        assert np.all(sim.data.xfrc_applied == 0.0)


def test_unpowered_character_falls() -> None:
    """Without a controller the humanoid collapses: the fall detector must see it."""
    sim = Simulation.default()
    sim.run(3.0)
    assert sim.has_fallen()


def test_runaway_inside_a_step_is_located_and_state_kept_good() -> None:
    """A divergence that starts mid-step is replayed to its first bad step and DOF."""
    sim = Simulation.default()
    sim.step(10)
    hand = sim.index.body_id("left_hand")
    sim.model.body_mass[hand] = 1e-3  # an absurd hand: its wrist servo makes it explode
    sim.model.body_inertia[hand] = 1e-6
    sim.model.dof_armature[sim.index.joint("left_hand").dofs] = 0.0
    sim.controller = Controller(sim, ControlTargets(pose={"left_hand": (1.0, 0.5)}))
    with pytest.raises(SimulationDivergedError) as error:
        sim.step(2000)
    assert error.value.dof_name.startswith("left_hand")
    assert np.isfinite(sim.data.qpos).all() and np.isfinite(sim.data.qvel).all()
