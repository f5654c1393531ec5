//! The simulator's world as Foxglove scene primitives.

use foxglove::messages::{
    Color, CubePrimitive, CylinderPrimitive, Pose, Quaternion, SceneEntity, SceneUpdate, Timestamp,
    Vector3,
};

/// One solid of a world, in world metres (z up, standing on the floor).
#[derive(Debug, Clone, PartialEq)]
pub enum Solid {
    /// A box: footprint centre, footprint size, rotation about z (radians), height.
    Cube {
        /// Footprint centre.
        center: [f64; 2],
        /// Footprint size along its own axes.
        size: [f64; 2],
        /// Counter-clockwise rotation, radians.
        yaw: f64,
        /// Height.
        height: f64,
        /// A wall (drawn darker) or a box.
        wall: bool,
    },
    /// A vertical cylinder.
    Cylinder {
        /// Footprint centre.
        center: [f64; 2],
        /// Radius.
        radius: f64,
        /// Height.
        height: f64,
    },
}

/// The walls (as thin boxes along their centre lines), boxes and cylinders of `world`.
pub fn scene_of(world: &sim::World) -> Vec<Solid> {
    let mut out = Vec::new();
    for w in &world.walls {
        let (dx, dy) = (w.to[0] - w.from[0], w.to[1] - w.from[1]);
        out.push(Solid::Cube {
            center: [0.5 * (w.from[0] + w.to[0]), 0.5 * (w.from[1] + w.to[1])],
            size: [dx.hypot(dy), w.thickness],
            yaw: dy.atan2(dx),
            height: w.height,
            wall: true,
        });
    }
    for b in &world.boxes {
        out.push(Solid::Cube {
            center: b.center,
            size: b.size,
            yaw: b.rotation_deg.to_radians(),
            height: b.height,
            wall: false,
        });
    }
    for c in &world.cylinders {
        out.push(Solid::Cylinder {
            center: c.center,
            radius: c.radius,
            height: c.height,
        });
    }
    out
}

/// A rotation of `yaw` radians about z.
pub(crate) fn yaw_quaternion(yaw: f64) -> Quaternion {
    Quaternion {
        x: 0.0,
        y: 0.0,
        z: (0.5 * yaw).sin(),
        w: (0.5 * yaw).cos(),
    }
}

fn pose(x: f64, y: f64, z: f64, yaw: f64) -> Option<Pose> {
    Some(Pose {
        position: Some(Vector3 { x, y, z }),
        orientation: Some(yaw_quaternion(yaw)),
    })
}

/// One entity `world` in frame `world` holding every solid.
pub(crate) fn scene_update(solids: &[Solid], stamp: Timestamp) -> SceneUpdate {
    let mut entity = SceneEntity {
        timestamp: Some(stamp),
        frame_id: "world".into(),
        id: "world".into(),
        frame_locked: true,
        ..Default::default()
    };
    for s in solids {
        match *s {
            Solid::Cube {
                center,
                size,
                yaw,
                height,
                wall,
            } => entity.cubes.push(CubePrimitive {
                pose: pose(center[0], center[1], 0.5 * height, yaw),
                size: Some(Vector3 {
                    x: size[0],
                    y: size[1],
                    z: height,
                }),
                color: Some(if wall {
                    Color {
                        r: 0.55,
                        g: 0.55,
                        b: 0.6,
                        a: 1.0,
                    }
                } else {
                    Color {
                        r: 0.8,
                        g: 0.55,
                        b: 0.3,
                        a: 1.0,
                    }
                }),
            }),
            Solid::Cylinder {
                center,
                radius,
                height,
            } => entity.cylinders.push(CylinderPrimitive {
                pose: pose(center[0], center[1], 0.5 * height, 0.0),
                size: Some(Vector3 {
                    x: 2.0 * radius,
                    y: 2.0 * radius,
                    z: height,
                }),
                bottom_scale: 1.0,
                top_scale: 1.0,
                color: Some(Color {
                    r: 0.3,
                    g: 0.6,
                    b: 0.8,
                    a: 1.0,
                }),
            }),
        }
    }
    SceneUpdate {
        deletions: Vec::new(),
        entities: vec![entity],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wall_becomes_a_box_along_its_centre_line() {
        let world = sim::worlds::load("room").expect("bundled").expect("parses");
        let solids = scene_of(&world);
        assert_eq!(
            solids.len(),
            world.walls.len() + world.boxes.len() + world.cylinders.len()
        );
        let w = &world.walls[0];
        let Solid::Cube { center, size, .. } = &solids[0] else {
            panic!("a wall is a cube")
        };
        let len = (w.to[0] - w.from[0]).hypot(w.to[1] - w.from[1]);
        assert!((size[0] - len).abs() < 1e-9);
        assert!((center[0] - 0.5 * (w.from[0] + w.to[0])).abs() < 1e-9);
    }

    #[test]
    fn yaw_quaternion_is_unit_and_about_z() {
        let q = yaw_quaternion(1.0);
        assert!((q.z * q.z + q.w * q.w - 1.0).abs() < 1e-12);
        assert_eq!((q.x, q.y), (0.0, 0.0));
    }
}
