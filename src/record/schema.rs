//! JSON schemas of the recording's channels (`jsonschema` encoding).
//!
//! The viewing channels use Foxglove's well-known schema names (foxglove.SceneUpdate,
//! foxglove.FrameTransform, foxglove.Log), which is what makes Foxglove draw them with no
//! plugin; their schema text describes the fields this recorder writes. The data channels have
//! marblemaze's own schemas, which Foxglove shows as raw messages and can plot.

use serde_json::{Value, json};

fn time(description: &str) -> Value {
    json!({
        "type": "object",
        "title": "time",
        "description": description,
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
        }
    })
}

fn number(description: &str) -> Value {
    json!({ "type": ["number", "null"], "description": description })
}

fn xy(description: &str, unit: &str) -> Value {
    json!({
        "type": "object",
        "description": format!("{description} ({unit}); null stands for a missing value"),
        "properties": { "x": number("x component"), "y": number("y component") }
    })
}

fn vector3(description: &str) -> Value {
    json!({
        "title": "foxglove.Vector3",
        "type": "object",
        "description": description,
        "properties": {
            "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" }
        }
    })
}

fn quaternion(description: &str) -> Value {
    json!({
        "title": "foxglove.Quaternion",
        "type": "object",
        "description": description,
        "properties": {
            "x": { "type": "number" }, "y": { "type": "number" },
            "z": { "type": "number" }, "w": { "type": "number" }
        }
    })
}

fn pose(description: &str) -> Value {
    json!({
        "title": "foxglove.Pose",
        "type": "object",
        "description": description,
        "properties": {
            "position": vector3("position"),
            "orientation": quaternion("orientation")
        }
    })
}

fn color() -> Value {
    json!({
        "title": "foxglove.Color",
        "type": "object",
        "description": "RGBA, each between 0 and 1",
        "properties": {
            "r": { "type": "number" }, "g": { "type": "number" },
            "b": { "type": "number" }, "a": { "type": "number" }
        }
    })
}

fn sized_primitive(title: &str, description: &str) -> Value {
    json!({
        "title": title,
        "type": "object",
        "description": description,
        "properties": {
            "pose": pose("centre and orientation"),
            "size": vector3("size along each axis, metres"),
            "color": color()
        }
    })
}

fn to_bytes(v: &Value) -> Vec<u8> {
    // Serialising a `Value` built here cannot fail (string keys only); an empty schema would
    // still leave the file readable.
    serde_json::to_vec(v).unwrap_or_default()
}

/// foxglove.SceneUpdate (entities with cubes, spheres, cylinders and lines).
pub(crate) fn scene_update() -> Vec<u8> {
    let line = json!({
        "title": "foxglove.LinePrimitive",
        "type": "object",
        "properties": {
            "type": { "type": "integer", "description": "0 line strip, 1 line loop, 2 line list" },
            "pose": pose("origin of the points"),
            "thickness": { "type": "number" },
            "scale_invariant": { "type": "boolean" },
            "points": { "type": "array", "items": vector3("a point") },
            "color": color(),
            "colors": { "type": "array", "items": color() },
            "indices": { "type": "array", "items": { "type": "integer" } }
        }
    });
    let entity = json!({
        "title": "foxglove.SceneEntity",
        "type": "object",
        "properties": {
            "timestamp": time("timestamp of the entity"),
            "frame_id": { "type": "string" },
            "id": { "type": "string" },
            "lifetime": {
                "type": "object", "title": "duration",
                "properties": { "sec": { "type": "integer" }, "nsec": { "type": "integer" } }
            },
            "frame_locked": { "type": "boolean" },
            "metadata": { "type": "array", "items": {
                "title": "foxglove.KeyValuePair", "type": "object",
                "properties": { "key": { "type": "string" }, "value": { "type": "string" } }
            } },
            "arrows": { "type": "array", "items": { "type": "object" } },
            "cubes": { "type": "array", "items": sized_primitive("foxglove.CubePrimitive", "a box") },
            "spheres": { "type": "array", "items": sized_primitive("foxglove.SpherePrimitive", "a sphere") },
            "cylinders": { "type": "array", "items": {
                "title": "foxglove.CylinderPrimitive", "type": "object",
                "properties": {
                    "pose": pose("centre"), "size": vector3("size"),
                    "bottom_scale": { "type": "number" }, "top_scale": { "type": "number" },
                    "color": color()
                }
            } },
            "lines": { "type": "array", "items": line },
            "triangles": { "type": "array", "items": { "type": "object" } },
            "texts": { "type": "array", "items": { "type": "object" } },
            "models": { "type": "array", "items": { "type": "object" } }
        }
    });
    to_bytes(&json!({
        "title": "foxglove.SceneUpdate",
        "description": "An update to the entities displayed in a 3D scene",
        "type": "object",
        "properties": {
            "deletions": { "type": "array", "items": {
                "title": "foxglove.SceneEntityDeletion", "type": "object",
                "properties": {
                    "timestamp": time("deletion time"),
                    "type": { "type": "integer", "description": "0 matching id, 1 all" },
                    "id": { "type": "string" }
                }
            } },
            "entities": { "type": "array", "items": entity }
        }
    }))
}

/// foxglove.FrameTransform.
pub(crate) fn frame_transform() -> Vec<u8> {
    to_bytes(&json!({
        "title": "foxglove.FrameTransform",
        "description": "A transform between two reference frames in 3D space",
        "type": "object",
        "properties": {
            "timestamp": time("timestamp of the transform"),
            "parent_frame_id": { "type": "string" },
            "child_frame_id": { "type": "string" },
            "translation": vector3("translation of the child frame's origin in the parent frame"),
            "rotation": quaternion("rotation of the child frame in the parent frame")
        }
    }))
}

/// foxglove.Log.
pub(crate) fn log() -> Vec<u8> {
    to_bytes(&json!({
        "title": "foxglove.Log",
        "description": "A log message",
        "type": "object",
        "properties": {
            "timestamp": time("timestamp of the log message"),
            "level": { "type": "integer", "description": "0 unknown, 1 debug, 2 info, 3 warning, 4 error, 5 fatal" },
            "message": { "type": "string" },
            "name": { "type": "string" },
            "file": { "type": "string" },
            "line": { "type": "integer", "minimum": 0 }
        }
    }))
}

/// marblemaze.GameInfo.
pub(crate) fn info() -> Vec<u8> {
    to_bytes(&json!({
        "title": "marblemaze.GameInfo",
        "description": "Who played which maze with which seed; written once, first",
        "type": "object",
        "properties": {
            "timestamp": time("game start"),
            "format": { "type": "string", "const": super::wire::FORMAT_NAME },
            "version": { "type": "integer" },
            "player": { "type": "string", "description": "teacher, robot, ..." },
            "seed": { "type": "integer", "minimum": 0 },
            "control_hz": number("control rate, Hz"),
            "note": { "type": "string" },
            "maze_name": { "type": "string" },
            "maze_toml": { "type": "string", "description": "the maze file the game was played on" }
        }
    }))
}

/// marblemaze.Step.
pub(crate) fn step() -> Vec<u8> {
    to_bytes(&json!({
        "title": "marblemaze.Step",
        "description": "One control period: what the robot saw and what really happened (board frame, SI)",
        "type": "object",
        "properties": {
            "timestamp": time("game time"),
            "step": { "type": "integer", "minimum": 0, "description": "control period index" },
            "observed": {
                "type": "object",
                "description": "the observation: filtered noisy position, its velocity, measured angles",
                "properties": {
                    "time": number("game time, s"),
                    "position": xy("marble centre", "m"),
                    "velocity": xy("marble velocity", "m/s"),
                    "angles": xy("measured board angles", "rad")
                }
            },
            "truth": {
                "type": "object",
                "description": "the true state",
                "properties": {
                    "time": number("game time, s"),
                    "position": xy("marble centre", "m"),
                    "velocity": xy("marble velocity", "m/s"),
                    "angles": xy("actual board angles", "rad"),
                    "command": xy("commanded board angles", "rad")
                }
            }
        }
    }))
}

/// marblemaze.GameEvent.
pub(crate) fn event() -> Vec<u8> {
    to_bytes(&json!({
        "title": "marblemaze.GameEvent",
        "description": "A penalty (hole, no progress), the goal, or the time limit",
        "type": "object",
        "properties": {
            "timestamp": time("when"),
            "time": number("game time, s"),
            "event": {
                "type": "object",
                "properties": {
                    "kind": { "enum": ["fell_in_hole", "no_progress", "reached_goal", "time_limit"] },
                    "hole": { "type": "integer", "description": "index of the hole" },
                    "at": xy("where the marble was", "m"),
                    "replaced_at": xy("where the game put it back", "m")
                },
                "required": ["kind"]
            }
        }
    }))
}

/// marblemaze.GameResult.
pub(crate) fn result() -> Vec<u8> {
    to_bytes(&json!({
        "title": "marblemaze.GameResult",
        "description": "The game's outcome; written last",
        "type": "object",
        "properties": {
            "timestamp": time("game end"),
            "reached_goal": { "type": "boolean" },
            "time_s": number("game time including penalties, s"),
            "failures": { "type": "integer", "minimum": 0 },
            "path_length_m": number("length of the printed path, m"),
            "avg_velocity_m_s": number("path length over time, m/s")
        }
    }))
}

/// marblemaze.PrimitivePerformance.
pub(crate) fn performance() -> Vec<u8> {
    let state = json!({
        "type": "object",
        "properties": {
            "position": { "type": "array", "items": { "type": "number" }, "description": "[x, y], m" },
            "velocity": { "type": "array", "items": { "type": "number" }, "description": "[vx, vy], m/s" },
            "angles": xy("board angles", "rad")
        }
    });
    to_bytes(&json!({
        "title": "marblemaze.PrimitivePerformance",
        "description": "One primitive performance (performed by a player, or cut from observed play)",
        "type": "object",
        "properties": {
            "timestamp": time("start of the performance"),
            "name": { "type": "string", "description": "the paper's name of the primitive" },
            "performance": {
                "type": "object",
                "properties": {
                    "primitive": { "enum": ["RollToCorner", "RollOffWall", "RollFromWall", "Guide", "Corner"] },
                    "subgoal": { "type": ["object", "null"] },
                    "start_time": { "type": "number" },
                    "end_time": { "type": "number" },
                    "start": state.clone(),
                    "end": state,
                    "end_reason": { "type": "string" },
                    "progress": { "type": "number", "description": "m along the printed path" }
                }
            }
        }
    }))
}
