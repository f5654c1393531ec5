//! A MiddEval3 `calib.txt`: parsed alone, then as the fifth file of a tiny 4x3 scene.
//!
//! Seeds: the Tsukuba `calib.txt`.
#![no_main]

use std::path::Path;
use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use stereo::DisparityMap;
use stereopilot_io::{Calib, Scene, encode_pfm};

/// The other four files of a 4x3 scene: two PGMs, a PFM and a PGM mask.
fn scene_files() -> &'static [Vec<u8>; 4] {
    static FILES: OnceLock<[Vec<u8>; 4]> = OnceLock::new();
    FILES.get_or_init(|| {
        let pgm = |v: u8| [b"P5\n4 3\n255\n".as_slice(), &[v; 12]].concat();
        let truth = DisparityMap::from_vec(4, 3, vec![1.5; 12]).unwrap();
        [pgm(10), pgm(20), encode_pfm(&truth), pgm(255)]
    })
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let parsed = Calib::parse(text);
    match &parsed {
        Ok(c) => {
            assert!(c.ndisp > 0);
            assert!(c.vmin.into_iter().chain(c.vmax).all(f32::is_finite), "{c:?}");
        }
        Err(e) => assert!(!e.contains('\n'), "{e}"),
    }
    let [l, r, t, m] = scene_files();
    let scene = Scene::from_bytes("fuzz", [l, r, t, m, data], Path::new("scene"));
    match (&parsed, scene) {
        (Ok(c), Ok(s)) => assert_eq!(&s.calib, c),
        (Ok(c), Err(e)) => assert!(
            c.width.zip(c.height).is_some_and(|s| s != (4, 3)),
            "{c:?} refused: {e}"
        ),
        (Err(_), Ok(_)) => panic!("a scene took a calib.txt that does not parse"),
        (Err(_), Err(_)) => {}
    }
});
