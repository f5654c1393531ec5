//! The failure the memory is for: a large textureless wall ahead. Far away its edges are in
//! view and the matcher's scan-line fill makes the whole wall valid; once an edge leaves the
//! view the wall is invalid, and up close it fills the view. The region rule never sees it
//! close. The robot drives the scene closed-loop: the decider's speeds move the simulated
//! robot (with 10% wheel slip, so the true motion is *not* what was commanded) and, as
//! commanded, the memory.

mod scene;

use avoid::{Decider, Decision, DecisionParams, DisparityView, Outcome};
use scene::*;

const DT: f32 = 0.1;
/// The robot really covers 90% of the commanded distance.
const SLIP: f32 = 0.9;
/// Metres per second per speed step (the memory's default motion model).
const STEP_MPS: f32 = 0.25 / 7.0;

/// A wall at world `x`, laterally `from..to`, textureless: valid only while both of its
/// edges are in view (the scan-line fill needs both), else all invalid.
struct Scene {
    wall_x: f32,
    from: f32,
    to: f32,
    /// Other things, at world x, always valid.
    others: Vec<Panel>,
}

impl Scene {
    fn render(&self, travelled: f32) -> Vec<f32> {
        let depth = self.wall_x - travelled;
        let wall = Panel {
            depth,
            from: self.from,
            to: self.to,
            top: 1.5,
            valid: edges_in_view(depth, self.from, self.to),
        };
        let mut panels = vec![wall];
        panels.extend(self.others.iter().map(|p| Panel {
            depth: p.depth - travelled,
            ..*p
        }));
        render(&panels, true)
    }
}

/// What happened on one drive toward the wall.
struct Drive {
    /// The true distance to the wall and the outcome, frame by frame, up to and including
    /// the first frame that was not forward.
    frames: Vec<(f32, Outcome)>,
}

impl Drive {
    fn first_not_forward(&self) -> Option<&(f32, Outcome)> {
        self.frames
            .iter()
            .find(|(_, o)| o.decision != Decision::Forward)
    }
    fn closest(&self) -> f32 {
        self.frames.last().unwrap().0
    }
}

/// Drives straight at the wall until the first non-forward decision or a collision (true
/// distance under 5 cm).
fn drive(scene: &Scene, mut decider: Decider, with_memory: bool) -> Drive {
    let mut memory = memory();
    let mut travelled = 0.0;
    let mut frames = Vec::new();
    for _ in 0..400 {
        let distance = scene.wall_x - travelled;
        if distance < 0.05 {
            break;
        }
        let data = scene.render(travelled);
        let map = DisparityView::new(&data, W, H, MAX).unwrap();
        let out = if with_memory {
            decider.decide_remembering(&map, &mut memory).unwrap()
        } else {
            decider.decide(&map).unwrap()
        };
        let speeds = out.speeds;
        let forward = out.decision == Decision::Forward;
        frames.push((distance, out));
        if !forward {
            break;
        }
        // The world moves by what the wheels really did, the memory by the command.
        let v = 0.5 * f32::from(speeds.left + speeds.right) * STEP_MPS;
        travelled += SLIP * v * DT;
        memory.advance(speeds, DT);
    }
    Drive { frames }
}

/// The full-width wall: 0.8 m wide, 2 m ahead; both edges in view until 0.81 m, it fills
/// the view from 0.81 m, and hides the floor (the only texture left) from 0.54 m on.
fn full_wall() -> Scene {
    Scene {
        wall_x: 2.0,
        from: -0.4,
        to: 0.4,
        others: vec![],
    }
}

#[test]
fn full_wall_the_robot_without_blind_stop_drives_into_it_unless_it_remembers() {
    // Like the original robot: no stop when blind (blind_share 0 never stops).
    let params = DecisionParams {
        blind_share: 0.0,
        ..Default::default()
    };
    let scene = full_wall();
    // The scene really is textureless up close: all invalid from 0.54 m on.
    assert!(scene.render(1.5).iter().all(|&d| d < 0.0));
    assert!(scene.render(0.5).iter().any(|&d| d > 0.0)); // 1.5 m: the whole wall valid

    let without = drive(&scene, params.build().unwrap(), false);
    assert!(without.first_not_forward().is_none());
    assert!(without.closest() < 0.1, "reached {} m", without.closest());

    let with = drive(&scene, params.build().unwrap(), true);
    let (distance, out) = with.first_not_forward().expect("the memory turns it");
    assert!(
        (0.3..0.6).contains(distance),
        "turned {distance} m from the wall"
    );
    assert!(matches!(out.decision, Decision::Left | Decision::Right));
    // Nothing measured made that decision: the map was all invalid.
    assert!(out.regions.iter().all(|r| r.valid_share == 0.0), "{out:?}");
}

#[test]
fn full_wall_makes_the_default_policy_blind_where_the_floor_vanishes() {
    // With a level camera the wall hides the floor (at f*h/(H-1-cy) = 0.54 m) before it is
    // within the close distance (0.417 m): the default policy is blind first, with or
    // without memory, and turns in place (or stops, with turn_when_blind off). The memory
    // does not change this case; it is recorded here so that a change of either rule shows.
    let scene = full_wall();
    for (turn_when_blind, want) in [(true, Decision::Left), (false, Decision::Stop)] {
        let params = DecisionParams {
            turn_when_blind,
            ..Default::default()
        };
        for with_memory in [false, true] {
            let run = drive(&scene, params.build().unwrap(), with_memory);
            let (distance, out) = run.first_not_forward().unwrap();
            assert_eq!(out.decision, want, "memory {with_memory}");
            assert!((0.5..0.6).contains(distance), "blind at {distance}");
        }
    }
}

/// A textureless panel covering the center and the right (lateral -0.05..0.35 m, 1.5 m
/// ahead) in front of a textured far wall (4 m): its right edge leaves the view at 0.71 m,
/// and from then on the panel is invalid while the left of the view stays valid, so the
/// default policy is not blind until the panel fills the view (0.1 m).
fn partial_wall() -> Scene {
    Scene {
        wall_x: 1.5,
        from: -0.05,
        to: 0.35,
        others: vec![Panel::wall(4.0)],
    }
}

#[test]
fn partial_wall_default_policy_drives_into_it_unless_it_remembers() {
    let scene = partial_wall();
    let params = DecisionParams::default();

    let without = drive(&scene, params.build().unwrap(), false);
    // Forward until the panel fills the view (then blind, too late).
    if let Some((distance, out)) = without.first_not_forward() {
        assert!(
            *distance < 0.12 && out.decision != Decision::Forward,
            "{out:?} at {distance}"
        );
    }
    assert!(without.closest() < 0.12, "reached {} m", without.closest());
    // Not blind on the way: the left of the view stays valid.
    let (_, late) = without.frames.iter().find(|(d, _)| *d < 0.3).unwrap();
    assert!(late.regions[0].valid_share > 0.3, "{late:?}");
    assert!(late.regions[1].valid_share == 0.0 && late.regions[2].valid_share == 0.0);

    let with = drive(&scene, params.build().unwrap(), true);
    let (distance, out) = with.first_not_forward().expect("the memory turns it");
    assert!(
        (0.3..0.6).contains(distance),
        "turned {distance} m from the wall"
    );
    // Toward the open side, and on the memory alone: nothing measured is close (the
    // center sees only the floor in front of the panel, the right nothing).
    assert_eq!(out.decision, Decision::Left, "{out:?}");
    assert!(out.regions.iter().all(|r| !r.close), "{out:?}");
    assert!(out.regions[2].near.is_none(), "{out:?}");
    // The memory also slowed it down on the way.
    let slowest = with
        .frames
        .iter()
        .map(|(_, o)| o.speeds.left)
        .min()
        .unwrap();
    assert!(slowest < 5, "slowest {slowest}");
}
