//! Segmentation of scripted play on board A, where the primitives are known by construction: a
//! marble tilted from open space against the left edge and down it into the bottom-left corner
//! (a Guide, then a Roll To Corner), held there with the board almost level (a Corner), then
//! rolled along the bottom edge into the corner with the short wall (a Roll To Corner).

use marblemaze::primitive::Primitive;
use marblemaze::record::{GameInfo, GameRecording, StepSample, read_recording_bytes};
use marblemaze::segment::{CriticalEvent, SegmentParams, Segmenter};
use mazesim::geometry::{BoardAngles, Direction4, Point2, Vec2};
use mazesim::maze::Maze;
use mazesim::sim::{Observation, SimConfig, Simulator};

fn deg(x: f64, y: f64) -> BoardAngles {
    BoardAngles::new(x.to_radians(), y.to_radians())
}

/// Play the script; returns the simulator and every step.
fn scripted() -> (Simulator, Vec<StepSample>) {
    let maze = Maze::builtin("A").unwrap();
    let mut sim = Simulator::new(maze.clone(), SimConfig::for_maze(&maze), 4).unwrap();
    sim.place_marble(Point2::new(0.03, 0.05), Vec2::zeros())
        .unwrap();
    let mut steps = vec![StepSample {
        observation: sim.observation(),
        truth: sim.true_state(),
    }];
    let script = [
        (1.2, deg(-3.0, -3.0)),
        (1.0, deg(-0.4, -0.4)),
        (2.0, deg(3.0, -1.0)),
    ];
    for (seconds, command) in script {
        for _ in 0..(seconds * 60.0) as usize {
            sim.step(command);
            steps.push(StepSample {
                observation: sim.observation(),
                truth: sim.true_state(),
            });
        }
    }
    (sim, steps)
}

fn segmenter(sim: &Simulator) -> Segmenter {
    Segmenter::new(
        sim.maze(),
        sim.distance_table().clone(),
        SegmentParams::default(),
    )
}

#[test]
fn scripted_play_is_cut_at_its_critical_events() {
    let (sim, steps) = scripted();
    let obs: Vec<Observation> = steps.iter().map(|s| s.observation).collect();
    let seg = segmenter(&sim).segment(&obs);
    let kinds: Vec<Primitive> = seg
        .performances
        .iter()
        .map(|p| p.performance.primitive)
        .collect();
    println!("{kinds:?}");
    for p in &seg.performances {
        let q = &p.performance;
        println!(
            "{:>14} {:5.2}-{:5.2} s from ({:.3}, {:.3}) to ({:.3}, {:.3})",
            q.primitive.name(),
            q.start_time,
            q.end_time,
            q.start.position.x,
            q.start.position.y,
            q.end.position.x,
            q.end.position.y
        );
    }
    assert_eq!(kinds.first(), Some(&Primitive::Guide));
    let rtc_corner_rtc = kinds.windows(3).any(|w| {
        w == [
            Primitive::RollToCorner,
            Primitive::Corner,
            Primitive::RollToCorner,
        ]
    });
    assert!(rtc_corner_rtc, "{kinds:?}");
    // The last performance ends at rest in the corner of the bottom edge and the short wall.
    let last = &seg.performances.last().unwrap().performance;
    let r = sim.maze().marble_radius;
    let corner = Point2::new(0.100 - 0.0025 - r, r);
    assert!(
        (last.end.position - corner).norm() < 0.003,
        "{:?}",
        last.end.position
    );
    // The Corner sits in the bottom-left corner.
    let c = seg
        .performances
        .iter()
        .find(|p| p.performance.primitive == Primitive::Corner)
        .unwrap();
    assert!((c.performance.start.position - Point2::new(r, r)).norm() < 0.003);
    // The performances tile the play: each starts on the sample after the previous one ends.
    for w in seg.performances.windows(2) {
        assert_eq!(w[0].end_index, w[1].start_index);
    }
    assert_eq!(seg.performances.last().unwrap().end_index, obs.len());
    // The events: it meets a wall, lies against two walls, stops.
    assert!(
        seg.events
            .iter()
            .any(|e| matches!(e, CriticalEvent::MeetsWall { .. }))
    );
    assert!(
        seg.events
            .iter()
            .any(|e| matches!(e, CriticalEvent::TwoWalls { .. }))
    );
    assert!(
        seg.events
            .iter()
            .any(|e| matches!(e, CriticalEvent::Stops { .. }))
    );
}

#[test]
fn each_performance_carries_its_global_and_local_state_and_outcome() {
    let (sim, steps) = scripted();
    let obs: Vec<Observation> = steps.iter().map(|s| s.observation).collect();
    let seg = segmenter(&sim).segment(&obs);
    let table = sim.distance_table();
    for p in &seg.performances {
        let q = &p.performance;
        let first = &obs[p.start_index];
        let last = &obs[p.end_index - 1];
        assert_eq!(
            (q.start_time, q.start.position, q.start.velocity),
            (first.time, first.position, first.velocity)
        );
        assert_eq!(
            (q.end_time, q.end.position, q.end.angles),
            (last.time, last.position, last.angles)
        );
        assert!(q.subgoal.is_none());
        let progress = table.distance(first.position) - table.distance(last.position);
        assert!((q.progress - progress).abs() < 1e-12);
        // The local frame's forward axis is the desired direction at the start.
        let forward = table.desired_direction(first.position);
        assert_eq!(p.local.frame.forward, forward);
        let v = first.velocity;
        let expect = Vec2::new(v.dot(&forward.unit()), v.dot(&forward.left().unit()));
        assert!((p.local.velocity - expect).norm() < 1e-12);
    }
    // In the bottom-left corner the Corner sees walls on two sides.
    let c = seg
        .performances
        .iter()
        .find(|p| p.performance.primitive == Primitive::Corner)
        .unwrap();
    let f = c.local.features.as_array();
    let walls = f
        .iter()
        .filter(|x| format!("{x:?}").contains("Wall") || format!("{x:?}").contains("Corner"))
        .count();
    assert!(walls >= 2, "{f:?} facing {:?}", c.local.frame.forward);
    let _ = Direction4::ALL;
}

#[test]
fn segments_are_recorded_with_the_game_and_read_back() {
    let (sim, steps) = scripted();
    let obs: Vec<Observation> = steps.iter().map(|s| s.observation).collect();
    let seg = segmenter(&sim).segment(&obs);
    let mut game = GameRecording::new(GameInfo {
        player: "scripted".into(),
        maze: sim.maze().clone(),
        seed: 4,
        control_hz: 60.0,
        note: String::new(),
    });
    game.steps = steps;
    game.segments = seg.records();
    let back = read_recording_bytes(&game.to_mcap_bytes().unwrap(), "segments").unwrap();
    assert_eq!(back.segments, game.segments);
    // Segmenting what was read back gives the same segments: the file holds all it needs.
    let again = segmenter(&sim).segment(&back.observations());
    assert_eq!(again.records(), game.segments);
}
