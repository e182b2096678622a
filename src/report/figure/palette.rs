//! The colour palette: Okabe and Ito's eight colours, safe for the common forms of
//! colour-blindness (Okabe & Ito 2008, "Color Universal Design").
//!
//! Ordered so the first few are distinct also in greyscale print; yellow, which is hard
//! to see on white, comes last.

/// The palette as `#rrggbb` strings; a series' colour index is taken modulo its length.
pub const PALETTE: [&str; 8] = [
    "#0072B2", // blue
    "#D55E00", // vermillion
    "#009E73", // bluish green
    "#E69F00", // orange
    "#CC79A7", // reddish purple
    "#56B4E9", // sky blue
    "#000000", // black
    "#F0E442", // yellow
];

/// The colour for palette index `i` (wrapping around).
pub fn color(i: usize) -> &'static str {
    PALETTE[i % PALETTE.len()]
}

/// Resolves the colour index of each series: an explicit index is kept; `None` takes the
/// next palette entry that no series names explicitly, cycling when all are taken.
pub fn assign(explicit: &[Option<usize>]) -> Vec<usize> {
    let mut taken = [false; PALETTE.len()];
    for i in explicit.iter().flatten() {
        taken[i % PALETTE.len()] = true;
    }
    let free: Vec<usize> = (0..PALETTE.len()).filter(|&i| !taken[i]).collect();
    let mut next = 0usize;
    explicit
        .iter()
        .map(|c| match c {
            Some(i) => *i,
            None => {
                let i = if free.is_empty() {
                    next % PALETTE.len()
                } else {
                    free[next % free.len()]
                };
                next += 1;
                i
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_colours_avoid_explicit_ones() {
        assert_eq!(assign(&[None, None]), [0, 1]);
        assert_eq!(assign(&[Some(0), Some(0), None]), [0, 0, 1]);
        assert_eq!(assign(&[None, Some(1), None]), [0, 1, 2]);
        assert_eq!(color(9), PALETTE[1]);
    }
}
