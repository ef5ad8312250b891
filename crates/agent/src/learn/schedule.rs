//! Pure schedules of training (ε, learning rate, curriculum length).

/// Linear interpolation from `start` (step 0) to `end` (step `steps`), constant afterwards.
///
/// `steps == 0` gives `end` at once.
pub fn linear(start: f64, end: f64, steps: usize, step: usize) -> f64 {
    if steps == 0 || step >= steps {
        return end;
    }
    start + (end - start) * (step as f64 / steps as f64)
}

/// A step-wise linear schedule of integers: `base` until the first increment, then `increments` equal
/// steps, one every `period` steps, ending exactly at `max` (never below `base`).
///
/// Used by the length curriculum: `L(step) = base + (max − base) · min(⌊step / period⌋, increments) / increments`.
pub fn staircase(base: usize, max: usize, increments: usize, period: usize, step: usize) -> usize {
    if max <= base {
        return base;
    }
    if increments == 0 {
        return max;
    }
    let k = (step / period.max(1)).min(increments);
    base + ((max - base) * k).div_ceil(increments)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_decays_then_stays() {
        assert_eq!(linear(1.0, 0.05, 100, 0), 1.0);
        assert!((linear(1.0, 0.0, 100, 50) - 0.5).abs() < 1e-12);
        assert_eq!(linear(1.0, 0.05, 100, 100), 0.05);
        assert_eq!(linear(1.0, 0.05, 100, 10_000), 0.05);
        assert_eq!(linear(1.0, 0.05, 0, 0), 0.05);
        // Monotone.
        let mut last = f64::INFINITY;
        for t in 0..120 {
            let v = linear(1.0, 0.1, 100, t);
            assert!(v <= last);
            last = v;
        }
    }

    #[test]
    fn staircase_grows_in_equal_steps_to_max() {
        // Paper: base 25, 20 increments, every 5000 steps.
        assert_eq!(staircase(25, 125, 20, 5000, 0), 25);
        assert_eq!(staircase(25, 125, 20, 5000, 4999), 25);
        assert_eq!(staircase(25, 125, 20, 5000, 5000), 30);
        assert_eq!(staircase(25, 125, 20, 5000, 50_000), 75);
        assert_eq!(staircase(25, 125, 20, 5000, 100_000), 125);
        assert_eq!(staircase(25, 125, 20, 5000, 1_000_000), 125);
        // Shorter maximum than base: constant.
        assert_eq!(staircase(25, 20, 20, 5000, 100_000), 25);
        // Uneven division still ends at max.
        assert_eq!(staircase(25, 32, 20, 10, 200), 32);
        let mut last = 0;
        for t in (0..300).step_by(7) {
            let v = staircase(25, 32, 20, 10, t);
            assert!(v >= last && v <= 32);
            last = v;
        }
    }
}
