//! Tests of the parent module.

use super::*;

#[test]
fn running_mean_is_trailing() {
    let v = [1.0, 2.0, 3.0, 4.0, 5.0];
    assert_eq!(running_mean(&v, 2), vec![1.0, 1.5, 2.5, 3.5, 4.5]);
    assert_eq!(running_mean(&v, 3), vec![1.0, 1.5, 2.0, 3.0, 4.0]);
    assert_eq!(running_mean(&v, 50), vec![1.0, 1.5, 2.0, 2.5, 3.0]);
    assert_eq!(running_mean(&v, 1), v.to_vec());
    assert!(running_mean(&[], 50).is_empty());
    let long: Vec<f64> = (0..3000).map(|i| (i % 7) as f64 * 0.1).collect();
    let r = running_mean(&long, 50);
    let want: f64 = long[2950..3000].iter().sum::<f64>() / 50.0;
    assert!((r[2999] - want).abs() < 1e-12);
}

#[test]
fn held_out_aggregates() {
    let ms = [
        Metrics {
            start_error: 0.0,
            end_error: 0.1,
            clearance: 0.5,
            ..Metrics::default()
        },
        Metrics {
            start_error: 0.2,
            end_error: 0.3,
            clearance: -0.5,
            ..Metrics::default()
        },
    ];
    let h = HeldOut::from_metrics(&ms, |m| m.clearance >= 0.0);
    assert_eq!(h.success_rate, 0.5);
    assert!((h.start_error - 0.1).abs() < 1e-15 && (h.end_error - 0.2).abs() < 1e-15);
    assert_eq!((h.clearance_mean, h.clearance_min), (0.0, -0.5));
    assert_eq!(h.collision_rate, 0.5);
}
