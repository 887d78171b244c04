//! Colours of the laws, derived from a law's index in [`LawKind::ALL`]: the first ten are the
//! usual categorical palette, every further one a hue stepped round the colour wheel by the
//! golden angle (so any number of laws gets distinct colours, and adding a law changes no
//! other law's colour).

use common::LawKind;
use plotters::style::RGBColor;

/// The first colours handed out, in order (index 0, 1, ...).
const FIRST: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(23, 190, 207),
    RGBColor(188, 189, 34),
    RGBColor(127, 127, 127),
];

/// An RGB colour from hue (degrees), saturation and lightness (0..1).
fn hsl(h: f64, s: f64, l: f64) -> RGBColor {
    let c = (1.0 - (2.0 * l - 1.0).abs()) * s;
    let hp = (h.rem_euclid(360.0)) / 60.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = l - c / 2.0;
    let byte = |v: f64| ((v + m) * 255.0).round().clamp(0.0, 255.0) as u8;
    RGBColor(byte(r), byte(g), byte(b))
}

/// The `i`-th colour: ten categorical colours first, then golden-angle hues at two alternating lightnesses.
pub fn color_at(i: usize) -> RGBColor {
    match FIRST.get(i) {
        Some(c) => *c,
        None => {
            let k = (i - FIRST.len()) as f64;
            let l = if (i - FIRST.len()) % 2 == 0 {
                0.45
            } else {
                0.6
            };
            hsl(20.0 + 137.507_764 * k, 0.7, l)
        }
    }
}

/// The index of `law` in [`LawKind::ALL`].
pub fn law_index(law: LawKind) -> usize {
    LawKind::ALL.iter().position(|&l| l == law).unwrap_or(0)
}

/// The colour of a law: [`color_at`] its index in [`LawKind::ALL`].
pub fn law_color(law: LawKind) -> RGBColor {
    color_at(law_index(law))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_hundred_colours_are_distinct() {
        let v: Vec<RGBColor> = (0..100).map(color_at).collect();
        for (i, a) in v.iter().enumerate() {
            for b in &v[i + 1..] {
                assert_ne!((a.0, a.1, a.2), (b.0, b.1, b.2));
            }
        }
    }

    #[test]
    fn hsl_primaries() {
        let p = |c: RGBColor| (c.0, c.1, c.2);
        assert_eq!(p(hsl(0.0, 1.0, 0.5)), (255, 0, 0));
        assert_eq!(p(hsl(120.0, 1.0, 0.5)), (0, 255, 0));
        assert_eq!(p(hsl(240.0, 1.0, 0.5)), (0, 0, 255));
    }
}
