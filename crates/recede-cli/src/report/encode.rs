//! Byte encodings: PNG, base64 (for the page's data URIs) and the GIF's fixed palette.

use std::collections::HashMap;

use super::common::palette;

/// Encodes RGB pixels (3 bytes a pixel, row-major) as an 8-bit RGB PNG.
pub(crate) fn png_rgb(rgb: &[u8], w: u32, h: u32) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        enc.set_compression(png::Compression::Fast);
        let mut writer = enc.write_header().map_err(|e| e.to_string())?;
        writer.write_image_data(rgb).map_err(|e| e.to_string())?;
        writer.finish().map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// Standard base64 with padding (RFC 4648, section 4).
pub(crate) fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [
            chunk[0],
            chunk.get(1).copied().unwrap_or(0),
            chunk.get(2).copied().unwrap_or(0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        out.push(ALPHABET[(n >> 18) as usize & 63] as char);
        out.push(ALPHABET[(n >> 12) as usize & 63] as char);
        out.push(if chunk.len() > 1 {
            ALPHABET[(n >> 6) as usize & 63] as char
        } else {
            '='
        });
        out.push(if chunk.len() > 2 {
            ALPHABET[n as usize & 63] as char
        } else {
            '='
        });
    }
    out
}

/// The palette index kept for "unchanged" pixels in the animation's delta frames.
pub(crate) const TRANSPARENT: u8 = 255;

/// A fixed 256-colour palette for the animation (255 colours and [`TRANSPARENT`]): every report colour blended with white
/// at 16 levels (what anti-aliased edges on the white paper produce), a grey ramp for
/// text, and the rest filled with a coarse colour cube. Pixels map to their nearest
/// entry; the map is cached, so a frame costs one hash look-up a pixel.
pub(crate) struct FixedPalette {
    colors: Vec<[u8; 3]>,
    cache: HashMap<[u8; 3], u8>,
}

impl FixedPalette {
    pub(crate) fn new() -> Self {
        let mut colors: Vec<[u8; 3]> = vec![];
        let push = |c: [u8; 3], colors: &mut Vec<[u8; 3]>| {
            if colors.len() < usize::from(TRANSPARENT) && !colors.contains(&c) {
                colors.push(c);
            }
        };
        // Exact colours first, so they win ties.
        for c in palette::ALL {
            push([c.0, c.1, c.2], &mut colors);
        }
        // Grey ramp (text anti-aliasing).
        for k in 0..=32u32 {
            let g = (k * 255 / 32) as u8;
            push([g, g, g], &mut colors);
        }
        // Each colour blended with white.
        for c in palette::ALL {
            for k in 1..16u32 {
                let mix = |v: u8| ((u32::from(v) * k + 255 * (16 - k)) / 16) as u8;
                push([mix(c.0), mix(c.1), mix(c.2)], &mut colors);
            }
        }
        // Fill up with a colour cube for anything else (overlaps of two colours).
        'cube: for r in 0..6u32 {
            for g in 0..6u32 {
                for b in 0..6u32 {
                    if colors.len() >= usize::from(TRANSPARENT) {
                        break 'cube;
                    }
                    push(
                        [(r * 51) as u8, (g * 51) as u8, (b * 51) as u8],
                        &mut colors,
                    );
                }
            }
        }
        while colors.len() < usize::from(TRANSPARENT) {
            colors.push([255, 255, 255]);
        }
        Self {
            colors,
            cache: HashMap::new(),
        }
    }

    /// The palette as `r, g, b` triples, 768 bytes.
    pub(crate) fn bytes(&self) -> Vec<u8> {
        let mut b: Vec<u8> = self.colors.iter().flatten().copied().collect();
        b.extend([255, 255, 255]);
        b
    }

    /// The index of the colour nearest to `c` (squared RGB distance, first wins ties).
    pub(crate) fn index(&mut self, c: [u8; 3]) -> u8 {
        if let Some(&i) = self.cache.get(&c) {
            return i;
        }
        let mut best = 0usize;
        let mut best_d = u32::MAX;
        for (i, p) in self.colors.iter().enumerate() {
            let d = (0..3)
                .map(|k| {
                    let e = i32::from(p[k]) - i32::from(c[k]);
                    (e * e) as u32
                })
                .sum::<u32>();
            if d < best_d {
                best_d = d;
                best = i;
            }
        }
        let i = best as u8;
        self.cache.insert(c, i);
        i
    }

    /// Appends the palette indices of an RGB row to `out`, with [`TRANSPARENT`] where
    /// the pixel equals the one in `prev` (when given).
    pub(crate) fn push_row(&mut self, rgb: &[u8], prev: Option<&[u8]>, out: &mut Vec<u8>) {
        match prev {
            None => out.extend(rgb.chunks_exact(3).map(|p| self.index([p[0], p[1], p[2]]))),
            Some(prev) => {
                out.extend(rgb.chunks_exact(3).zip(prev.chunks_exact(3)).map(|(p, q)| {
                    if p == q {
                        TRANSPARENT
                    } else {
                        self.index([p[0], p[1], p[2]])
                    }
                }))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (raw, enc) in cases {
            assert_eq!(base64(raw.as_bytes()), enc);
        }
    }

    #[test]
    fn palette_keeps_report_colours_exact() {
        let mut p = FixedPalette::new();
        assert_eq!(p.bytes().len(), 768);
        for c in palette::ALL {
            let i = p.index([c.0, c.1, c.2]) as usize;
            assert_eq!(p.colors[i], [c.0, c.1, c.2]);
        }
    }
}
