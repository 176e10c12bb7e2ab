//! Writing frames: PNG and animated GIF (atomically), and the `--size` argument.

use super::*;

/// Refuses an image size the targets cannot have.
pub(super) fn check_size(width: u32, height: u32) -> Result<()> {
    if width == 0 || height == 0 || width > 8192 || height > 8192 {
        bail!("image size {width}x{height} is out of range (1 to 8192)");
    }
    Ok(())
}

/// Encodes RGBA8 as a PNG file (atomically).
pub fn write_png(path: &std::path::Path, width: u32, height: u32, rgba: &[u8]) -> Result<()> {
    let mut bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut bytes, width, height);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().context("PNG header")?;
        w.write_image_data(rgba).context("PNG data")?;
    }
    crate::output::write_atomic(path, &bytes)
}

/// Encodes frames as an animated GIF at half resolution (atomically).
pub fn write_gif(
    path: &std::path::Path,
    width: u32,
    height: u32,
    frames: &[Vec<u8>],
    fps: f64,
) -> Result<()> {
    let (w2, h2) = ((width / 2).max(1), (height / 2).max(1));
    let mut bytes = Vec::new();
    {
        let mut enc =
            gif::Encoder::new(&mut bytes, w2 as u16, h2 as u16, &[]).context("GIF header")?;
        enc.set_repeat(gif::Repeat::Infinite)
            .context("GIF repeat")?;
        for rgba in frames {
            let mut half = vec![0u8; (w2 * h2 * 4) as usize];
            for y in 0..h2 as usize {
                for x in 0..w2 as usize {
                    for c in 0..4 {
                        let at = |yy: usize, xx: usize| {
                            u32::from(rgba[((yy * width as usize) + xx) * 4 + c])
                        };
                        let s = at(2 * y, 2 * x)
                            + at(2 * y, 2 * x + 1)
                            + at(2 * y + 1, 2 * x)
                            + at(2 * y + 1, 2 * x + 1);
                        half[(y * w2 as usize + x) * 4 + c] = (s / 4) as u8;
                    }
                }
            }
            let mut frame = gif::Frame::from_rgba_speed(w2 as u16, h2 as u16, &mut half, 20);
            frame.delay = (100.0 / fps).round() as u16;
            enc.write_frame(&frame).context("GIF frame")?;
        }
    }
    crate::output::write_atomic(path, &bytes)
}

/// Parses `WIDTHxHEIGHT`.
pub fn parse_size(s: &str) -> std::result::Result<(u32, u32), crate::error::InputError> {
    let bad = || {
        crate::error::InputError::field(
            std::path::Path::new("<command line>"),
            "--size",
            format!("`{s}` is not WIDTHxHEIGHT"),
            "write e.g. --size 1280x720",
        )
    };
    let (w, h) = s.split_once('x').ok_or_else(bad)?;
    let (w, h): (u32, u32) = (w.parse().map_err(|_| bad())?, h.parse().map_err(|_| bad())?);
    if w == 0 || h == 0 || w > 8192 || h > 8192 {
        return Err(bad());
    }
    Ok((w, h))
}
