//! MiddEval3 scene folders: `im0.png`, `im1.png`, `disp0GT.pfm`, `mask0nocc.png`, `calib.txt`.

use std::path::{Path, PathBuf};

use stereo::{DisparityMap, GrayImage};

use crate::IoError;
use crate::image_file::decode_gray;
use crate::pfm::{decode_pfm, pfm_to_disparity};

/// The parts of `calib.txt` that stereopilot uses; other keys (`cam0`, `doffs`, `baseline`,
/// ...) are accepted and ignored.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calib {
    /// Disparity search range to use: `0..ndisp`.
    pub ndisp: u32,
    /// Image width, if given.
    pub width: Option<usize>,
    /// Image height, if given.
    pub height: Option<usize>,
    /// Smallest true disparity, if given.
    pub vmin: Option<f32>,
    /// Largest true disparity, if given.
    pub vmax: Option<f32>,
}

impl Calib {
    /// Parses `key=value` lines; `ndisp` is required.
    pub fn parse(text: &str) -> Result<Self, String> {
        let mut c = Calib {
            ndisp: 0,
            width: None,
            height: None,
            vmin: None,
            vmax: None,
        };
        let mut ndisp = None;
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let Some((key, value)) = line.split_once('=') else {
                return Err(format!("line {}: expected key=value, got {line:?}", n + 1));
            };
            let (key, value) = (key.trim(), value.trim());
            // Finite as an f32, what it is kept as: `1e300` is not a disparity.
            let num = |what: &str| -> Result<f32, String> {
                value
                    .parse::<f32>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| format!("line {}: {what}={value:?} is not a number", n + 1))
            };
            let count = |what: &str| -> Result<usize, String> {
                value
                    .parse::<usize>()
                    .map_err(|_| format!("line {}: {what}={value:?} is not a whole number", n + 1))
            };
            match key {
                "ndisp" => ndisp = Some(count("ndisp")?),
                "width" => c.width = Some(count("width")?),
                "height" => c.height = Some(count("height")?),
                "vmin" => c.vmin = Some(num("vmin")?),
                "vmax" => c.vmax = Some(num("vmax")?),
                _ => {}
            }
        }
        c.ndisp = match ndisp {
            Some(0) => return Err("ndisp is 0".into()),
            Some(n) => u32::try_from(n).map_err(|_| format!("ndisp {n} is too large"))?,
            None => return Err("no ndisp= line".into()),
        };
        Ok(c)
    }
}

/// A loaded scene: a rectified pair with ground truth.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The folder name (or the name given to [`Scene::from_bytes`]).
    pub name: String,
    /// Left image, grey.
    pub left: GrayImage,
    /// Right image, grey.
    pub right: GrayImage,
    /// Ground-truth left disparity, [`stereo::INVALID`] where unknown.
    pub truth: DisparityMap,
    /// Occlusion mask: 255 non-occluded, 128 occluded, 0 no ground truth.
    pub mask: GrayImage,
    /// Calibration.
    pub calib: Calib,
}

/// The files of a scene, in the order they are checked.
pub const SCENE_FILES: [&str; 5] = [
    "im0.png",
    "im1.png",
    "disp0GT.pfm",
    "mask0nocc.png",
    "calib.txt",
];

impl Scene {
    /// Loads a MiddEval3 scene folder; a missing or inconsistent file is an error naming it.
    pub fn load(dir: &Path) -> Result<Self, IoError> {
        if !dir.is_dir() {
            return Err(IoError::Scene {
                path: dir.to_path_buf(),
                msg: "not a scene folder".into(),
            });
        }
        let mut bytes: Vec<Vec<u8>> = Vec::with_capacity(SCENE_FILES.len());
        for f in SCENE_FILES {
            let p = dir.join(f);
            if !p.is_file() {
                return Err(IoError::Scene {
                    path: dir.to_path_buf(),
                    msg: format!("scene folder has no {f}"),
                });
            }
            bytes.push(std::fs::read(&p).map_err(|e| IoError::io(&p, e))?);
        }
        let name = dir
            .canonicalize()
            .ok()
            .as_deref()
            .unwrap_or(dir)
            .file_name()
            .map_or_else(
                || dir.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
        let files: [&[u8]; 5] = std::array::from_fn(|i| bytes[i].as_slice());
        Self::from_bytes(&name, files, dir)
    }

    /// Builds a scene from the contents of its five files, in [`SCENE_FILES`] order; errors
    /// name files under `dir`.
    pub fn from_bytes(name: &str, files: [&[u8]; 5], dir: &Path) -> Result<Self, IoError> {
        let at = |f: &str| -> PathBuf { dir.join(f) };
        let left = decode_gray(files[0], &at("im0.png"))?;
        let right = decode_gray(files[1], &at("im1.png"))?;
        let truth = decode_pfm(files[2])
            .and_then(pfm_to_disparity)
            .map_err(|e| e.at(at("disp0GT.pfm")))?;
        let mask = decode_gray(files[3], &at("mask0nocc.png"))?;
        let text = std::str::from_utf8(files[4]).map_err(|_| IoError::Scene {
            path: at("calib.txt"),
            msg: "not text".into(),
        })?;
        let calib = Calib::parse(text).map_err(|msg| IoError::Scene {
            path: at("calib.txt"),
            msg,
        })?;
        let size = (left.width(), left.height());
        let check = |what: &str, w: usize, h: usize| -> Result<(), IoError> {
            if (w, h) == size {
                Ok(())
            } else {
                Err(IoError::Scene {
                    path: at(what),
                    msg: format!("is {w}x{h} but im0.png is {}x{}", size.0, size.1),
                })
            }
        };
        check("im1.png", right.width(), right.height())?;
        check("disp0GT.pfm", truth.width(), truth.height())?;
        check("mask0nocc.png", mask.width(), mask.height())?;
        if let (Some(w), Some(h)) = (calib.width, calib.height) {
            check("calib.txt", w, h)?;
        }
        Ok(Self {
            name: name.to_string(),
            left,
            right,
            truth,
            mask,
            calib,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calib_ignores_unknown_keys_and_needs_ndisp() {
        let c = Calib::parse(
            "cam0=[1 0 2; 0 1 3; 0 0 1]\ndoffs=0\nbaseline=160\nwidth=10\nheight=5\nndisp=16\nisint=0\nvmin=1.5\n",
        )
        .unwrap();
        assert_eq!(
            (c.ndisp, c.width, c.height, c.vmin),
            (16, Some(10), Some(5), Some(1.5))
        );
        assert!(Calib::parse("width=3").unwrap_err().contains("ndisp"));
        assert!(
            Calib::parse("ndisp=abc")
                .unwrap_err()
                .contains("not a whole number")
        );
        assert!(Calib::parse("ndisp=0").is_err());
        assert!(Calib::parse("garbage").unwrap_err().contains("key=value"));
        for bad in ["vmin=1e300", "vmax=-1e39", "vmin=inf", "vmax=nan"] {
            let e = Calib::parse(&format!("ndisp=16\n{bad}")).unwrap_err();
            assert!(
                e.starts_with("line 2: ") && e.ends_with("is not a number"),
                "{e}"
            );
        }
    }
}
