//! Disparity pictures: a scaled grey map and a colour-mapped one (turbo, invalid black),
//! and side-by-side composition for figures and previews.

use stereo::{DisparityMap, GrayImage, is_valid};

/// A packed 8-bit RGB image.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `width * height * 3` bytes, row-major.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// A black image.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0; width * height * 3],
        }
    }

    /// A grey image drawn in RGB.
    pub fn from_gray(g: &GrayImage) -> Self {
        Self {
            width: g.width(),
            height: g.height(),
            data: g.as_bytes().iter().flat_map(|&v| [v, v, v]).collect(),
        }
    }
}

/// Scales `d / max_disp` to 0..255; invalid pixels are 0 (black).
pub fn grayscale(map: &DisparityMap, max_disp: f32) -> GrayImage {
    let data = map
        .as_slice()
        .iter()
        .map(|&d| {
            if is_valid(d) && max_disp > 0.0 {
                (d / max_disp * 255.0).round().clamp(0.0, 255.0) as u8
            } else {
                0
            }
        })
        .collect();
    GrayImage::from_vec(map.width(), map.height(), data).expect("same size as the map")
}

/// Colours `d / max_disp` with the turbo map (blue far, red near); invalid pixels are black.
pub fn colorize(map: &DisparityMap, max_disp: f32) -> RgbImage {
    let data = map
        .as_slice()
        .iter()
        .flat_map(|&d| {
            if is_valid(d) && max_disp > 0.0 {
                let c = colorous::TURBO.eval_continuous((d / max_disp).clamp(0.0, 1.0) as f64);
                [c.r, c.g, c.b]
            } else {
                [0, 0, 0]
            }
        })
        .collect();
    RgbImage {
        width: map.width(),
        height: map.height(),
        data,
    }
}

/// Places images left to right with `gap` black pixels between them, top-aligned.
pub fn side_by_side(images: &[&RgbImage], gap: usize) -> RgbImage {
    let width =
        images.iter().map(|i| i.width).sum::<usize>() + gap * images.len().saturating_sub(1);
    let height = images.iter().map(|i| i.height).max().unwrap_or(0);
    let mut out = RgbImage::new(width, height);
    let mut x0 = 0;
    for img in images {
        for y in 0..img.height {
            let src = &img.data[y * img.width * 3..(y + 1) * img.width * 3];
            let dst = (y * width + x0) * 3;
            out.data[dst..dst + src.len()].copy_from_slice(src);
        }
        x0 += img.width + gap;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use stereo::INVALID;

    #[test]
    fn invalid_is_black_and_scale_is_linear() {
        let m = DisparityMap::from_vec(3, 1, vec![INVALID, 8.0, 16.0]).unwrap();
        assert_eq!(grayscale(&m, 16.0).as_bytes(), &[0, 128, 255]);
        let c = colorize(&m, 16.0);
        assert_eq!(&c.data[0..3], &[0, 0, 0]);
        // Turbo's far end is dark blue-violet, its near end dark red.
        let (far, near) = (&c.data[3..6], &c.data[6..9]);
        assert!(near[0] > near[2], "near end should be red: {near:?}");
        assert!(far != near);
    }

    #[test]
    fn side_by_side_places_images() {
        let a = RgbImage {
            width: 1,
            height: 2,
            data: vec![1; 6],
        };
        let b = RgbImage {
            width: 2,
            height: 1,
            data: vec![2; 6],
        };
        let s = side_by_side(&[&a, &b], 1);
        assert_eq!((s.width, s.height), (4, 2));
        assert_eq!(&s.data[0..12], &[1, 1, 1, 0, 0, 0, 2, 2, 2, 2, 2, 2]);
        assert_eq!(&s.data[12..24], &[1, 1, 1, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
    }
}
