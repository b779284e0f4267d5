//! Mask probabilities as colours: matplotlib's viridis (perceptually uniform, readable in grey and
//! by most colour-blind viewers), p = 0 dark purple, p = 1 yellow.

/// sRGB bytes of probability `p` (clamped to [0, 1]; NaN shows as 0).
pub fn viridis(p: f32) -> [u8; 3] {
    let p = if p.is_nan() { 0.0 } else { p.clamp(0.0, 1.0) };
    let c = colorous::VIRIDIS.eval_continuous(p as f64);
    [c.r, c.g, c.b]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ends_and_brightness() {
        // matplotlib's viridis: #440154 at 0, #fde725 at 1.
        assert_eq!(viridis(0.0), [0x44, 0x01, 0x54]);
        assert_eq!(viridis(1.0), [0xfd, 0xe7, 0x25]);
        let lum = |c: [u8; 3]| 0.2126 * c[0] as f32 + 0.7152 * c[1] as f32 + 0.0722 * c[2] as f32;
        let mut last = -1.0;
        for i in 0..=10 {
            let l = lum(viridis(i as f32 / 10.0));
            assert!(l > last, "viridis brightens monotonically");
            last = l;
        }
        assert_eq!(viridis(f32::NAN), viridis(0.0));
    }
}
