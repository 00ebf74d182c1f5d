//! Whether someone stood on the plate the whole time: the vertical force
//! against its own median (text files' Fz column and C3D platforms alike).

/// The share of the median |Fz| below which a sample is off the plate
/// (stepping off, or a plate no one stands on).
pub const OFF_PLATE_SHARE: f64 = 0.1;

/// The median of |Fz| over its finite samples, N.
pub(super) fn median_abs(fz_n: &[f64]) -> f64 {
    let mut sorted: Vec<f64> = fz_n
        .iter()
        .filter(|v| v.is_finite())
        .map(|v| v.abs())
        .collect();
    sorted.sort_by(f64::total_cmp);
    sorted.get(sorted.len() / 2).copied().unwrap_or(0.0)
}

/// The first sample whose Fz, in the direction of the load, is below
/// [`OFF_PLATE_SHARE`] of the median |Fz| (the first of all when the median
/// is 0), and the median. The load's direction is the sign most samples
/// have (z-down plates read a standing person as negative), so an Fz that
/// flips sign is off the plate where it flips, not a load.
pub(super) fn first_off_plate(fz_n: &[f64]) -> Option<(usize, f64)> {
    let median = median_abs(fz_n);
    if median <= 0.0 {
        return Some((0, median));
    }
    let finite = fz_n.iter().filter(|v| v.is_finite());
    let negative = finite.clone().filter(|v| **v < 0.0).count();
    let sign = if 2 * negative > finite.count() {
        -1.0
    } else {
        1.0
    };
    fz_n.iter()
        .position(|v| v.is_finite() && sign * v < OFF_PLATE_SHARE * median)
        .map(|i| (i, median))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dip_below_a_tenth_of_the_median_is_found() {
        let mut fz = vec![600.0; 100];
        assert_eq!(first_off_plate(&fz), None);
        fz[40] = 59.0;
        assert_eq!(first_off_plate(&fz), Some((40, 600.0)));
        fz[40] = f64::NAN;
        assert_eq!(first_off_plate(&fz), None);
        assert_eq!(first_off_plate(&[0.0; 5]), Some((0, 0.0)));
        assert_eq!(median_abs(&[-3.0, 1.0, 2.0]), 2.0);
    }

    #[test]
    fn a_load_of_either_sign_is_standing_and_a_sign_flip_is_not() {
        let down = vec![-600.0; 50];
        assert_eq!(first_off_plate(&down), None);
        let mut flipping: Vec<f64> = (0..50)
            .map(|i| if i % 2 == 0 { 600.0 } else { -600.0 })
            .collect();
        assert_eq!(first_off_plate(&flipping), Some((1, 600.0)));
        flipping[1] = 600.0;
        assert_eq!(first_off_plate(&flipping), Some((3, 600.0)));
    }
}
