//! Board textures stay within memory whatever the board's size: a large board renders with
//! coarser texels, one no texture can hold is a clear error rather than an abort.

use nalgebra::{Point2, Vector2};
use rig::error::CameraError;
use rig::render::{CameraModel, DEFAULT_CAMERA_HEIGHT, RenderStyle, Renderer, Scene, SceneHole};

fn renderer_for(scene: &Scene) -> Renderer {
    let camera = CameraModel::overhead(scene.board_size, 320, 180, DEFAULT_CAMERA_HEIGHT);
    Renderer::new(camera, RenderStyle::default(), 1).unwrap()
}

#[test]
fn a_five_metre_board_renders_where_the_camera_sees_it() {
    let mut scene = Scene::empty_board(5.0, 5.0);
    scene.holes.push(SceneHole {
        center: Point2::new(2.5, 2.5),
        radius: 0.5,
    });
    let frame = renderer_for(&scene).render(&scene).unwrap();
    // The hole is at the image centre, the bare board a quarter of the board to its left.
    let hole = frame.pixel(160, 90).unwrap();
    let board = frame.pixel(120, 90).unwrap();
    assert!(hole.iter().all(|&c| c < 60), "hole {hole:?}");
    assert!(
        board[0] > 150 && board[0] > board[1] && board[1] > board[2],
        "board {board:?}"
    );
}

#[test]
fn a_board_no_texture_can_hold_is_a_scene_error() {
    for size in [Vector2::new(1e300, 0.2), Vector2::new(1e7, 1e-3)] {
        let scene = Scene::empty_board(size.x, size.y);
        let error = renderer_for(&scene).render(&scene).unwrap_err();
        assert!(
            matches!(&error, rig::Error::Camera(CameraError::Scene(what)) if what.contains("texture")),
            "{error}"
        );
    }
}
