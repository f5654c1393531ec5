//! Matches a pair of PNGs with the command line's matching flags and writes the map's raw
//! bits, for the cross-architecture check in `scripts/arm.sh`: the same lines run natively
//! and under qemu-user, and the two outputs must be identical byte for byte. It needs only
//! this crate (and the flags' parser, `src/method.rs`, included as the fuzz target does), so
//! the check cross-builds no more than the matcher's own tests do.
//!
//!     cargo run -p stereo --example maps -- LEFT.png RIGHT.png OUT.bin [matching flags...]

use std::io::Write;

use clap::Parser;
use stereo::{DisparityMap, GrayImage, Matcher, luma601};

#[path = "../../../src/method.rs"]
#[allow(dead_code)]
mod method;

#[derive(Parser)]
struct Cli {
    left: std::path::PathBuf,
    right: std::path::PathBuf,
    out: std::path::PathBuf,
    #[command(flatten)]
    method: method::MethodArgs,
}

/// A PNG as grey (8-bit grey or RGB, BT.601 luma as the io crate converts).
fn read(path: &std::path::Path) -> Result<GrayImage, Box<dyn std::error::Error>> {
    let file = std::io::BufReader::new(std::fs::File::open(path)?);
    let mut reader = png::Decoder::new(file).read_info()?;
    let mut buf = vec![0; reader.output_buffer_size().ok_or("image too large")?];
    let info = reader.next_frame(&mut buf)?;
    let (w, h) = (info.width as usize, info.height as usize);
    let grey = match (info.color_type, info.bit_depth) {
        (png::ColorType::Grayscale, png::BitDepth::Eight) => buf[..w * h].to_vec(),
        (png::ColorType::Rgb, png::BitDepth::Eight) => buf[..w * h * 3]
            .chunks_exact(3)
            .map(|p| luma601(p[0], p[1], p[2]))
            .collect(),
        other => return Err(format!("{}: unsupported PNG {other:?}", path.display()).into()),
    };
    Ok(GrayImage::from_vec(w, h, grey)?)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let cli = Cli::parse();
    let params = cli.method.params(64)?;
    let (l, r) = (read(&cli.left)?, read(&cli.right)?);
    let (w, h) = (l.width(), l.height());
    let mut matcher = Matcher::new(params, w, h)?.with_threads(cli.method.threads() as usize);
    let mut map = DisparityMap::new(w, h);
    matcher.compute(&l.view(), &r.view(), &mut map)?;
    let mut out = std::io::BufWriter::new(std::fs::File::create(&cli.out)?);
    writeln!(out, "{w} {h}")?;
    for d in map.as_slice() {
        out.write_all(&d.to_bits().to_le_bytes())?;
    }
    out.flush()?;
    Ok(())
}
