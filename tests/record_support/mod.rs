//! Shared by the recording tests: a short, deterministic game on board A, played by a simple
//! scripted controller (tilt toward a point a little ahead on the printed path) and recorded.

#![allow(dead_code)]

use marblemaze::primitive::{EndReason, MarbleState, Performance, Primitive};
use marblemaze::record::{GameInfo, GameRecording, Recorder, StepSample, TimedEvent};
use mazesim::Maze;
use mazesim::geometry::BoardAngles;
use mazesim::sim::{Observation, SimConfig, Simulator};
use std::io::{Seek, Write};

/// The scripted controller's command for an observation.
pub fn command(sim: &Simulator, o: &Observation) -> BoardAngles {
    let target = sim.distance_table().point_ahead(o.position, 0.02);
    let max = sim.config().max_tilt;
    let d = target - o.position;
    // Proportional on position, damped on velocity; clamped to the servo's range.
    let a = d * 4.0 - o.velocity * 0.6;
    BoardAngles::new(a.x, a.y).clamped(max * 0.6)
}

/// The simulator the recording tests play on.
pub fn simulator(seed: u64) -> Simulator {
    Simulator::new(Maze::builtin("A").unwrap(), SimConfig::default(), seed).unwrap()
}

/// The header the recording tests write.
pub fn info(sim: &Simulator, seed: u64) -> GameInfo {
    GameInfo {
        player: "scripted".to_string(),
        maze: sim.maze().clone(),
        seed,
        control_hz: sim.config().control_hz,
        note: "recording test".to_string(),
    }
}

fn state(o: &Observation) -> MarbleState {
    MarbleState {
        position: o.position,
        velocity: o.velocity,
        angles: o.angles,
    }
}

/// Play `steps` control periods (or until the game ends), recording into `rec` when given, and
/// return the game as the test expects to read it back. Every second of play becomes one
/// "performed" Guide, so the performance channel is exercised too; `on_step` is called after
/// each recorded step with its game time.
pub fn play<W: Write + Seek>(
    seed: u64,
    steps: usize,
    mut rec: Option<&mut Recorder<W>>,
    mut on_step: impl FnMut(f64),
) -> (Simulator, GameRecording) {
    let mut sim = simulator(seed);
    let mut game = GameRecording::new(info(&sim, seed));
    let mut first = sim.observation();
    let mut first_index = 0;
    for i in 0..steps {
        if sim.is_done() {
            break;
        }
        let o = sim.observation();
        let report = sim.step(command(&sim, &o));
        let s = StepSample {
            observation: sim.observation(),
            truth: sim.true_state(),
        };
        let t = s.truth.time;
        for e in &report.events {
            if let Some(r) = rec.as_deref_mut() {
                r.event(t, e).unwrap();
            }
            game.events.push(TimedEvent { time: t, event: *e });
        }
        if let Some(r) = rec.as_deref_mut() {
            r.step(&s.observation, &s.truth).unwrap();
        }
        game.steps.push(s);
        if i + 1 - first_index == 60 {
            let p = Performance {
                primitive: Primitive::Guide,
                subgoal: None,
                start_time: first.time,
                end_time: s.observation.time,
                start: state(&first),
                end: state(&s.observation),
                end_reason: EndReason::Timeout,
                progress: 0.0,
            };
            if let Some(r) = rec.as_deref_mut() {
                r.performed(&p).unwrap();
            }
            game.performed.push(p);
            first = s.observation;
            first_index = i + 1;
        }
        on_step(t);
    }
    (sim, game)
}
