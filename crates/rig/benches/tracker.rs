//! Tracking and rendering cost at 640×360: `cargo bench -p rig --bench tracker`.
//!
//! `track` runs the tracker over a pre-rendered clip of a marble moving on a tilting board (the
//! frames are made outside the timed loop); the target is at least 500 frames/s, i.e. at most
//! 2 ms per frame. `render` is the simulated camera's cost per frame, reported separately since
//! it is not part of the tracker's budget.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use nalgebra::Point2;
use rig::camera::{Frame, FrameSource, SimulatedCamera};
use rig::render::{
    BoardTilt, CameraModel, DEFAULT_CAMERA_HEIGHT, DEFAULT_HEIGHT, DEFAULT_WIDTH, RenderStyle,
    SceneMarble, demo_scene,
};
use rig::tracker::{Tracker, TrackerConfig};
use std::hint::black_box;

const CLIP: usize = 240;

fn camera() -> (SimulatedCamera, TrackerConfig) {
    let scene = demo_scene(Some(Point2::new(0.1, 0.1)));
    let model = CameraModel::overhead(
        scene.board_size,
        DEFAULT_WIDTH,
        DEFAULT_HEIGHT,
        DEFAULT_CAMERA_HEIGHT,
    );
    let config = TrackerConfig::for_scene(&scene, Some(&model));
    let cam = SimulatedCamera::new(model, RenderStyle::default(), scene, 1).unwrap_or_else(|e| {
        panic!("simulated camera: {e}");
    });
    (cam, config)
}

fn step(cam: &mut SimulatedCamera) {
    let t = cam.next_time();
    let scene = cam.scene_mut();
    scene.marble = Some(SceneMarble {
        position: Point2::new(
            0.138 + 0.10 * (0.9 * t).cos(),
            0.115 + 0.075 * (1.4 * t).sin(),
        ),
        radius: 0.006,
    });
    scene.tilt = BoardTilt {
        x: 0.12 * (1.3 * t).sin(),
        y: 0.10 * (0.8 * t).cos(),
    };
}

fn bench(c: &mut Criterion) {
    let (mut cam, config) = camera();
    let clip: Vec<Frame> = (0..CLIP)
        .map(|_| {
            step(&mut cam);
            cam.next_frame().unwrap_or_else(|e| panic!("render: {e}"))
        })
        .collect();

    let mut group = c.benchmark_group("tracker_640x360");
    group.throughput(Throughput::Elements(CLIP as u64));
    group.bench_function("track", |b| {
        b.iter(|| {
            let mut tracker = Tracker::new(config.clone()).unwrap_or_else(|e| panic!("{e}"));
            for frame in &clip {
                black_box(tracker.process(black_box(frame)).ok());
            }
        })
    });
    group.finish();

    let mut group = c.benchmark_group("simulated_camera_640x360");
    group.throughput(Throughput::Elements(1));
    let mut frame = Frame::default();
    group.bench_function("render", |b| {
        b.iter(|| {
            step(&mut cam);
            cam.read_frame(&mut frame).unwrap_or_else(|e| panic!("{e}"));
            black_box(&frame);
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
