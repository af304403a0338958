//! The tracker on frames from the simulated camera: accuracy over a moving marble on a tilting
//! board, losing and finding the marble, board calibration from the markers, the Kalman
//! velocity, and the link checks (warm-up, dropped and late frames, restarts).

use nalgebra::{Point2, Rotation3, Vector2};
use rig::camera::{FrameSource, SimulatedCamera};
use rig::render::{
    BoardTilt, CameraModel, DEFAULT_CAMERA_HEIGHT, DEFAULT_HEIGHT, DEFAULT_WIDTH, RenderStyle,
    Scene, SceneMarble, demo_scene,
};
use rig::tracker::{TrackStatus, Tracker, TrackerConfig};

fn camera_for(scene: &Scene) -> CameraModel {
    CameraModel::overhead(
        scene.board_size,
        DEFAULT_WIDTH,
        DEFAULT_HEIGHT,
        DEFAULT_CAMERA_HEIGHT,
    )
}

fn setup(scene: Scene, seed: u64) -> (SimulatedCamera, Tracker) {
    let camera = camera_for(&scene);
    let tracker = Tracker::new(TrackerConfig::for_scene(&scene, Some(&camera))).unwrap();
    let sim = SimulatedCamera::new(camera, RenderStyle::default(), scene, seed).unwrap();
    (sim, tracker)
}

/// A Lissajous path over most of the field (up to ~0.1 m/s) on a board tilting by up to ~7°.
fn truth_at(t: f64) -> (Point2<f64>, BoardTilt) {
    let p = Point2::new(
        0.138 + 0.10 * (0.9 * t).cos(),
        0.115 + 0.075 * (1.4 * t).sin(),
    );
    let tilt = BoardTilt {
        x: 0.12 * (1.3 * t).sin(),
        y: 0.10 * (0.8 * t + 0.5).cos(),
    };
    (p, tilt)
}

#[test]
fn position_error_below_one_millimetre_rms_on_a_moving_marble() {
    let (mut cam, mut tracker) = setup(demo_scene(Some(Point2::new(0.2, 0.1))), 7);
    let (mut se_measured, mut se_filtered) = (0.0, 0.0);
    let (mut measured, mut n) = (0usize, 0usize);
    let mut worst: f64 = 0.0;
    for _ in 0..300 {
        let t = cam.next_time();
        let (p, tilt) = truth_at(t);
        cam.scene_mut().marble = Some(SceneMarble {
            position: p,
            radius: 0.006,
        });
        cam.scene_mut().tilt = tilt;
        let frame = cam.next_frame().unwrap();
        let est = tracker.process(&frame).unwrap();
        if est.status == TrackStatus::Warmup {
            continue;
        }
        assert_eq!(est.status, TrackStatus::Tracking, "frame {}", frame.seq);
        assert!(est.markers_found, "frame {}", frame.seq);
        let m = est.measured.unwrap();
        let f = est.position.unwrap();
        let e = (m - p).norm();
        worst = worst.max(e);
        se_measured += e * e;
        measured += 1;
        // The filter needs a few frames to find the velocity; score it after a quarter second.
        if frame.seq >= 15 {
            se_filtered += (f - p).norm_squared();
            n += 1;
        }
    }
    // Most of the 300 frames must have been scored, so a longer warm-up cannot thin the test.
    assert!(
        measured >= 290 && n >= 280,
        "{measured} frames measured, {n} filtered"
    );
    let rms_measured = (se_measured / measured as f64).sqrt();
    let rms_filtered = (se_filtered / n as f64).sqrt();
    println!(
        "measured RMS {:.3} mm (worst {:.3} mm), filtered RMS {:.3} mm",
        rms_measured * 1e3,
        worst * 1e3,
        rms_filtered * 1e3
    );
    assert!(rms_measured < 1e-3, "measured RMS {rms_measured} m");
    assert!(rms_filtered < 1e-3, "filtered RMS {rms_filtered} m");
    assert!(worst < 2e-3, "worst error {worst} m");
    assert_eq!(tracker.stats().dropped, 0);
    assert_eq!(tracker.stats().late, 0);
}

#[test]
fn marble_lost_then_found_again_by_the_wide_search() {
    let start = Point2::new(0.09, 0.09);
    let (mut cam, mut tracker) = setup(demo_scene(Some(start)), 11);
    for _ in 0..20 {
        let est = tracker.process(&cam.next_frame().unwrap()).unwrap();
        if est.status != TrackStatus::Warmup {
            assert_eq!(est.status, TrackStatus::Tracking);
        }
    }
    // The marble disappears (into a hole, or lifted off the board).
    cam.scene_mut().marble = None;
    let lost_after = tracker.config().lost_after;
    for k in 1..=lost_after + 5 {
        let est = tracker.process(&cam.next_frame().unwrap()).unwrap();
        assert_eq!(est.measured, None);
        assert_eq!(est.missing_frames, k);
        if k < lost_after {
            assert_eq!(est.status, TrackStatus::Missing, "missing frame {k}");
            let p = est.position.unwrap();
            assert!((p - start).norm() < 2e-3, "prediction drifted to {p}");
        } else {
            assert_eq!(est.status, TrackStatus::Lost, "missing frame {k}");
            assert_eq!(est.position, None);
        }
    }
    // It comes back far from where it was lost: only a whole-frame search can find it.
    let back = Point2::new(0.25, 0.20);
    cam.scene_mut().marble = Some(SceneMarble {
        position: back,
        radius: 0.006,
    });
    let searches = tracker.stats().wide_searches;
    let est = tracker.process(&cam.next_frame().unwrap()).unwrap();
    assert_eq!(est.status, TrackStatus::Tracking);
    assert_eq!(est.missing_frames, 0);
    let e = (est.measured.unwrap() - back).norm();
    assert!(e < 1e-3, "found {e} m from the truth");
    assert!(tracker.stats().wide_searches > searches);
    // And the next frame is tracked in the window again.
    let searches = tracker.stats().wide_searches;
    let est = tracker.process(&cam.next_frame().unwrap()).unwrap();
    assert_eq!(est.status, TrackStatus::Tracking);
    assert_eq!(tracker.stats().wide_searches, searches);
}

#[test]
fn homography_from_the_markers_matches_the_camera() {
    let mut scene = demo_scene(Some(Point2::new(0.15, 0.12)));
    scene.tilt = BoardTilt { x: 0.15, y: -0.1 };
    let mut camera = camera_for(&scene);
    // A camera mounted a little off centre and askew, so the map is a real perspective one.
    camera.position.x += 0.01;
    camera.position.y -= 0.008;
    camera.attitude = Rotation3::from_euler_angles(0.015, -0.01, 0.05);
    for m in scene.markers {
        let px = camera
            .project_board(scene.board_size, scene.tilt, m, 0.0)
            .unwrap();
        assert!(
            px.x > 10.0 && px.y > 10.0 && px.x < 629.0 && px.y < 349.0,
            "marker {m} at {px} is not well inside the image"
        );
    }
    let config = TrackerConfig::for_scene(&scene, Some(&camera));
    let mut tracker = Tracker::new(config).unwrap();
    let mut cam = SimulatedCamera::new(camera, RenderStyle::default(), scene.clone(), 3).unwrap();
    let mut last = None;
    for _ in 0..5 {
        last = Some(tracker.process(&cam.next_frame().unwrap()).unwrap());
    }
    let est = last.unwrap();
    assert!(est.markers_found);
    let truth = camera
        .board_homography(scene.board_size, scene.tilt, 0.0)
        .unwrap();
    let found = tracker.board_to_image().unwrap();
    let mut worst: f64 = 0.0;
    for i in 0..=10 {
        for j in 0..=10 {
            let p = Point2::new(0.276 * i as f64 / 10.0, 0.231 * j as f64 / 10.0);
            let e = (found.apply(p).unwrap() - truth.apply(p).unwrap()).norm();
            worst = worst.max(e);
        }
    }
    println!("homography: worst reprojection error {worst:.3} px over the field");
    assert!(worst < 0.5, "worst reprojection error {worst} px");
    let e = (est.measured.unwrap() - Point2::new(0.15, 0.12)).norm();
    assert!(e < 1e-3, "marble {e} m off");
}

#[test]
fn kalman_velocity_of_a_marble_rolling_straight() {
    let (mut cam, mut tracker) = setup(demo_scene(None), 5);
    let v = Vector2::new(0.05, -0.03);
    let p0 = Point2::new(0.08, 0.17);
    let mut last = None;
    for _ in 0..90 {
        let t = cam.next_time();
        cam.scene_mut().marble = Some(SceneMarble {
            position: p0 + v * t,
            radius: 0.006,
        });
        last = Some(tracker.process(&cam.next_frame().unwrap()).unwrap());
    }
    let est = last.unwrap();
    let ve = est.velocity.unwrap() - v;
    println!("velocity error after 1.5 s: {:.2} mm/s", ve.norm() * 1e3);
    assert!(ve.norm() < 0.005, "velocity error {} m/s", ve.norm());
}

#[test]
fn warmup_dropped_late_and_restarted_frames_are_reported() {
    let (mut cam, mut tracker) = setup(demo_scene(Some(Point2::new(0.1, 0.1))), 9);
    for k in 0..3 {
        let est = tracker.process(&cam.next_frame().unwrap()).unwrap();
        assert_eq!(est.status, TrackStatus::Warmup, "frame {k}");
        assert_eq!(est.position, None);
    }
    let est = tracker.process(&cam.next_frame().unwrap()).unwrap();
    assert_eq!(est.status, TrackStatus::Tracking);
    assert_eq!(est.timing.dropped, 0);
    assert!(!est.timing.late, "a 60 fps frame is on time");
    cam.drop_next(2);
    let est = tracker.process(&cam.next_frame().unwrap()).unwrap();
    assert_eq!(est.timing.dropped, 2);
    assert!(est.timing.late);
    assert!((est.timing.dt - 3.0 / 60.0).abs() < 1e-9);
    assert_eq!(tracker.stats().dropped, 2);

    // Late without a drop: the camera delivers the next frame 25 ms after this one.
    let mut frame = cam.next_frame().unwrap();
    frame.timestamp = est.timestamp + 0.025;
    let late = tracker.process(&frame).unwrap();
    assert_eq!(late.timing.dropped, 0);
    assert!(late.timing.late);

    // The stream restarts (sequence numbers start over): warm-up again, no old state.
    let (mut fresh, _) = setup(demo_scene(Some(Point2::new(0.2, 0.15))), 10);
    let est = tracker.process(&fresh.next_frame().unwrap()).unwrap();
    assert!(est.timing.restarted);
    assert_eq!(est.status, TrackStatus::Warmup);
    assert_eq!(tracker.stats().restarts, 1);
}

#[test]
fn a_jump_in_sequence_numbers_beyond_max_dropped_restarts_the_stream() {
    let (mut cam, mut tracker) = setup(demo_scene(Some(Point2::new(0.1, 0.1))), 11);
    let max = tracker.config().max_dropped;
    let mut next = |tracker: &mut Tracker, seq: u64| {
        let mut frame = cam.next_frame().unwrap();
        frame.seq = seq;
        tracker.process(&frame).unwrap()
    };
    for seq in 0..5 {
        next(&mut tracker, seq);
    }
    let est = next(&mut tracker, 5 + max);
    assert!(!est.timing.restarted);
    assert_eq!(
        est.timing.dropped, max,
        "a gap of max_dropped is frames dropped"
    );
    assert_eq!(est.status, TrackStatus::Tracking);

    // A corrupt counter, twice: as drops these would also overflow the sum of drops.
    for seq in [u64::MAX, 0, u64::MAX] {
        let est = next(&mut tracker, seq);
        assert!(est.timing.restarted, "frame {seq}");
        assert_eq!(est.timing.dropped, 0);
        assert_eq!(est.status, TrackStatus::Warmup);
    }
    next(&mut tracker, 0);
    let est = next(&mut tracker, max + 2);
    assert!(est.timing.restarted, "one past max_dropped");
    assert_eq!(tracker.stats().dropped, max);
    assert_eq!(tracker.stats().restarts, 5);
}

#[test]
fn same_seed_same_frames() {
    let scene = demo_scene(Some(Point2::new(0.1, 0.1)));
    let (mut a, _) = setup(scene.clone(), 42);
    let (mut b, _) = setup(scene.clone(), 42);
    let (mut c, _) = setup(scene, 43);
    let (fa, fb, fc) = (
        a.next_frame().unwrap(),
        b.next_frame().unwrap(),
        c.next_frame().unwrap(),
    );
    assert_eq!(fa, fb);
    assert_ne!(fa.data, fc.data);
    assert_eq!(
        (fa.width, fa.height, fa.data.len()),
        (640, 360, 640 * 360 * 3)
    );
}

#[test]
fn parallax_of_the_raised_marble_is_removed_with_the_intrinsics() {
    // Near a corner the camera sees the marble's centre, 6 mm above the surface, displaced
    // outward; without the intrinsics the tracker cannot tell.
    let corner = Point2::new(0.03, 0.03);
    let scene = demo_scene(Some(corner));
    let camera = camera_for(&scene);
    let mut errors = Vec::new();
    for intrinsics in [false, true] {
        let mut config = TrackerConfig::for_scene(&scene, Some(&camera));
        if !intrinsics {
            config.intrinsics = None;
        }
        let mut tracker = Tracker::new(config).unwrap();
        let mut cam =
            SimulatedCamera::new(camera, RenderStyle::default(), scene.clone(), 21).unwrap();
        let mut est = None;
        for _ in 0..5 {
            est = Some(tracker.process(&cam.next_frame().unwrap()).unwrap());
        }
        errors.push((est.unwrap().measured.unwrap() - corner).norm());
    }
    println!(
        "corner error: {:.3} mm without intrinsics, {:.3} mm with",
        errors[0] * 1e3,
        errors[1] * 1e3
    );
    assert!(errors[0] > 1e-3, "parallax {} m", errors[0]);
    assert!(errors[1] < 0.3e-3, "corrected error {} m", errors[1]);
}

#[test]
fn bad_frames_and_bad_settings_are_errors() {
    let scene = demo_scene(None);
    let mut tracker = Tracker::new(TrackerConfig::for_scene(&scene, None)).unwrap();
    let mut frame = rig::camera::Frame::new(64, 48);
    frame.data.truncate(100);
    let e = tracker.process(&frame).unwrap_err();
    assert!(e.to_string().contains("64x48"), "{e}");

    let mut config = TrackerConfig::for_scene(&scene, None);
    config.board_markers[2] = Point2::new(0.0, 0.0);
    config.board_markers[1] = Point2::new(0.0, 0.0);
    assert!(Tracker::new(config).is_err(), "markers on a line");
    let mut config = TrackerConfig::for_scene(&scene, None);
    config.late_gap = f64::NAN;
    assert!(Tracker::new(config).is_err());

    let mut bad = scene.clone();
    bad.marble = Some(SceneMarble {
        position: Point2::new(f64::NAN, 0.1),
        radius: 0.006,
    });
    let camera = camera_for(&scene);
    let mut cam = SimulatedCamera::new(camera, RenderStyle::default(), scene, 1).unwrap();
    *cam.scene_mut() = bad;
    let e = cam.next_frame().unwrap_err();
    assert!(e.to_string().contains("marble position"), "{e}");
}

#[test]
fn an_empty_frame_is_uncalibrated_not_an_error() {
    let scene = demo_scene(None);
    let mut tracker = Tracker::new(TrackerConfig::for_scene(&scene, None)).unwrap();
    let mut last = None;
    for seq in 0..6 {
        let mut frame = rig::camera::Frame::new(640, 360);
        frame.seq = seq;
        frame.timestamp = seq as f64 / 60.0;
        last = Some(tracker.process(&frame).unwrap());
    }
    let est = last.unwrap();
    assert_eq!(est.status, TrackStatus::Uncalibrated);
    assert!(!est.markers_found);
    assert_eq!(est.position, None);
}

#[test]
fn random_drops_and_jitter_are_counted_and_tracking_goes_on() {
    let scene = demo_scene(Some(Point2::new(0.12, 0.1)));
    let camera = camera_for(&scene);
    let mut tracker = Tracker::new(TrackerConfig::for_scene(&scene, Some(&camera))).unwrap();
    let mut cam = SimulatedCamera::new(camera, RenderStyle::default(), scene, 77)
        .unwrap()
        .with_drop_probability(0.1)
        .unwrap()
        .with_timestamp_jitter(0.001)
        .unwrap();
    let (mut gaps, mut late, mut after_gap) = (0u64, 0u64, 0u64);
    let mut last = None::<(u64, f64)>;
    for _ in 0..120 {
        let frame = cam.next_frame().unwrap();
        if let Some((seq, t)) = last {
            gaps += frame.seq - seq - 1;
            after_gap += u64::from(frame.seq - seq > 1);
            late += u64::from(frame.timestamp - t > 0.020);
        }
        last = Some((frame.seq, frame.timestamp));
        let est = tracker.process(&frame).unwrap();
        if est.status != TrackStatus::Warmup {
            assert_eq!(est.status, TrackStatus::Tracking, "frame {}", frame.seq);
        }
    }
    assert!(
        gaps > 3,
        "a 10 % drop rate over 120 frames drops some: {gaps}"
    );
    assert_eq!(tracker.stats().dropped, gaps);
    assert_eq!(tracker.stats().late, late);
    // A frame after a gap comes at least 33 ms - 2 x 6.7 ms (the jitter bound) after the last.
    assert!(
        late >= after_gap,
        "{late} late frames, {after_gap} after a gap"
    );
}

/// The game's clock is read from frame timestamps: one that goes back or leaps, with the
/// sequence numbers still counting on, is a restarted (or corrupt) stream, not a frame.
#[test]
fn a_timestamp_that_goes_back_or_leaps_restarts_the_stream() {
    let (mut cam, mut tracker) = setup(demo_scene(Some(Point2::new(0.1, 0.1))), 12);
    for _ in 0..5 {
        tracker.process(&cam.next_frame().unwrap()).unwrap();
    }
    let mut frame = cam.next_frame().unwrap();
    frame.timestamp += 1e4;
    let est = tracker.process(&frame).unwrap();
    assert!(est.timing.restarted, "a leap of 10 000 s");
    assert_eq!(est.status, TrackStatus::Warmup);
    for _ in 0..5 {
        let mut f = cam.next_frame().unwrap();
        f.timestamp += 1e4;
        assert!(!tracker.process(&f).unwrap().timing.restarted);
    }
    // And back to the camera's own clock: the timestamp goes back.
    let est = tracker.process(&cam.next_frame().unwrap()).unwrap();
    assert!(est.timing.restarted, "a timestamp going back");
    assert_eq!(tracker.stats().restarts, 2);
    // A frame a little late is only late.
    let mut f = cam.next_frame().unwrap();
    f.timestamp += 0.5;
    let est = tracker.process(&f).unwrap();
    assert!(!est.timing.restarted && est.timing.late);
}
