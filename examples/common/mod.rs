//! Shared by the examples that look at simulated frames.

use avoid::memory::CameraGeometry;
use sim::CameraRig;

/// The simulator's camera (`CameraRig::default()`: 320x240, 60 degrees, 6 cm baseline,
/// 10 cm high) as the obstacle memory and the floor detector model it, as `sim` builds it.
pub fn sim_camera() -> (CameraRig, CameraGeometry) {
    let rig = CameraRig::default();
    let geometry = CameraGeometry {
        focal_px: rig.focal_px() as f32,
        cx: rig.cx() as f32,
        cy: rig.cy() as f32,
        baseline_m: rig.baseline_m as f32,
        height_m: rig.height_m as f32,
    };
    (rig, geometry)
}
