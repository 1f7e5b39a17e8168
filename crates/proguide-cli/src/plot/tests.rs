//! Tests of the plotting layer.
use super::*;

fn tmp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("proguide-plot-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Checks the PNG signature and the IHDR width/height.
fn check_png(path: &Path, w: u32, h: u32) {
    let bytes = std::fs::read(path).unwrap();
    assert!(
        bytes.len() > 2000,
        "{} is only {} bytes",
        path.display(),
        bytes.len()
    );
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    assert_eq!((be(16), be(20)), (w, h));
}

fn linspace(a: f64, b: f64, n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| a + (b - a) * i as f64 / (n - 1) as f64)
        .collect()
}

/// A tiny deterministic generator for test data (no RNG dependency).
fn noise(i: usize) -> f64 {
    let x = ((i as f64 + 1.0) * 12.9898).sin() * 43758.5453;
    x - x.floor() - 0.5
}

fn line_panel() -> Panel {
    let xs = linspace(0.0, 10.0, 50);
    let ys: Vec<f64> = xs.iter().map(|x| x.sin()).collect();
    let zs: Vec<f64> = xs.iter().map(|x| (0.5 * x).cos()).collect();
    Panel {
        title: "lines".into(),
        x_label: "t".into(),
        y_label: "value".into(),
        series: vec![
            Series::line("sin", &xs, &ys, Rgb::BLUE, 2),
            Series::dashed("cos", &xs, &zs, Rgb::ORANGE, 2),
        ],
        ..Panel::default()
    }
}

/// Fig. 4-like: a wall with a window, samples, mean, tube, markers.
fn trajectory_panel() -> Panel {
    let t = linspace(0.0, 1.0, 100);
    let mean_x: Vec<f64> = t.iter().map(|t| 0.1 + 0.8 * t).collect();
    let mean_y: Vec<f64> = t
        .iter()
        .map(|t| 0.1 + 0.8 * t - 0.15 * (std::f64::consts::PI * t).sin())
        .collect();
    let sd: Vec<f64> = t
        .iter()
        .map(|t| 0.01 + 0.04 * (std::f64::consts::PI * t).sin())
        .collect();
    let samples: Vec<(Vec<f64>, Vec<f64>)> = (0..20)
        .map(|k| {
            let a = noise(k) * 2.0;
            let b = noise(k + 100) * 2.0;
            let xs = mean_x
                .iter()
                .zip(&sd)
                .map(|(m, s)| m + a * s * 0.5)
                .collect();
            let ys = mean_y.iter().zip(&sd).map(|(m, s)| m + b * s).collect();
            (xs, ys)
        })
        .collect();
    Panel {
        title: "samples over the wall".into(),
        x_label: "x".into(),
        y_label: "y".into(),
        x_range: Some((0.0, 1.0)),
        y_range: Some((0.0, 1.0)),
        equal_aspect: true,
        rects: vec![
            Rect {
                label: "wall".into(),
                ..Rect::new(0.49, 0.0, 0.51, 0.45, Rgb::DARK_GRAY)
            },
            Rect::new(0.49, 0.55, 0.51, 1.0, Rgb::DARK_GRAY),
        ],
        bands: vec![Band::tube(
            "±2σ",
            &mean_x,
            &mean_y,
            &sd,
            &sd,
            2.0,
            Rgb::BLUE,
        )],
        series: vec![
            Series::many("samples", &samples, Rgb::BLUE, Style::Line { width: 1 }).with_alpha(0.3),
            Series::line("mean", &mean_x, &mean_y, Rgb::BLUE, 3),
        ],
        markers: vec![
            Marker::cross(0.1, 0.1, "start", Rgb::RED),
            Marker::circle(0.5, 0.5, "window", Rgb::GREEN),
            Marker::cross(0.9, 0.9, "goal", Rgb::RED),
        ],
        legend: Some(LegendPos::UpperLeft),
        ..Panel::default()
    }
}

fn bars_panel() -> Panel {
    let n = 20;
    Panel {
        title: "relevance per weight".into(),
        x_label: "weight index".into(),
        y_label: "relevance".into(),
        bars: Some(Bars {
            categories: (0..n).map(|i| i.to_string()).collect(),
            groups: vec![
                BarGroup {
                    label: "start".into(),
                    values: (0..n).map(|i| (-(i as f64) / 2.0).exp()).collect(),
                    color: Rgb::BLUE,
                },
                BarGroup {
                    label: "via".into(),
                    values: (0..n)
                        .map(|i| (-((i as f64 - 5.0) / 2.0).powi(2)).exp())
                        .collect(),
                    color: Rgb::ORANGE,
                },
                BarGroup {
                    label: "end".into(),
                    values: (0..n)
                        .map(|i| (-((n - 1 - i) as f64) / 2.0).exp())
                        .collect(),
                    color: Rgb::GREEN,
                },
            ],
        }),
        ..Panel::default()
    }
}

fn scatter_panel() -> Panel {
    let before_x: Vec<f64> = (0..100).map(|i| noise(i) * 3.0).collect();
    let before_y: Vec<f64> = (0..100).map(|i| noise(i + 500) * 3.0).collect();
    let after_x: Vec<f64> = (0..100).map(|i| 2.0 + noise(i + 1000) * 0.3).collect();
    let after_y: Vec<f64> = (0..100).map(|i| noise(i + 1500) * 3.0).collect();
    Panel {
        title: "samples before/after".into(),
        x_label: "w1".into(),
        y_label: "w2".into(),
        equal_aspect: true,
        series: vec![
            Series::points("before", &before_x, &before_y, Rgb::GRAY, 3).with_alpha(0.6),
            Series::points("after", &after_x, &after_y, Rgb::RED, 3).with_alpha(0.8),
        ],
        ref_lines: vec![RefLine::vertical(2.0, "w1 = 2", Rgb::BLACK)],
        ..Panel::default()
    }
}

/// Three learning-curve panels, two methods, raw points + running mean.
fn learning_panels() -> Vec<Panel> {
    let n = 400;
    let it: Vec<f64> = (0..n).map(|i| i as f64).collect();
    let names = ["start error", "end error", "clearance"];
    names
        .iter()
        .enumerate()
        .map(|(k, name)| {
            let pro: Vec<f64> = (0..n)
                .map(|i| (1.0 + k as f64) * (-(i as f64) / 100.0).exp() + 0.3 * noise(i + 7 * k))
                .collect();
            let gpr: Vec<f64> = (0..n)
                .map(|i| (1.0 + k as f64) * 0.8 + 0.3 * noise(i + 3000 + k))
                .collect();
            let mut series = Vec::new();
            for (label, ys, c) in [
                ("PRO + GPR", &pro, Rgb::BLUE),
                ("GPR only", &gpr, Rgb::ORANGE),
            ] {
                series.push(Series::points("", &it, ys, c, 2).with_alpha(0.25));
                series.push(Series::line(
                    &format!("{label} (mean 50)"),
                    &it,
                    &proguide::selfimprove::running_mean(ys, 50),
                    c,
                    3,
                ));
            }
            Panel {
                title: name.to_string(),
                x_label: "inference".into(),
                y_label: name.to_string(),
                series,
                ..Panel::default()
            }
        })
        .collect()
}

#[test]
fn renders_each_kind_of_panel() {
    let dir = tmp_dir("kinds");
    let cases: Vec<(&str, Vec<Panel>, usize)> = vec![
        ("lines", vec![line_panel()], 1),
        ("trajectory", vec![trajectory_panel()], 1),
        ("bars", vec![bars_panel()], 1),
        ("scatter", vec![scatter_panel()], 1),
        ("learning", learning_panels(), 3),
        ("empty", vec![Panel::default()], 1),
    ];
    for (name, panels, cols) in cases {
        let path = dir.join(format!("{name}.png"));
        render_png(&path, name, &panels, cols, (600, 450)).unwrap();
        let rows = panels.len().div_ceil(cols) as u32;
        check_png(&path, 600 * cols as u32, 450 * rows + title_height(450));
        assert!(!dir.join(format!(".{name}.tmp.png")).exists());
    }
    let svg = dir.join("grid.svg");
    render_svg(&svg, "grid", &[line_panel(), bars_panel()], 2, (600, 450)).unwrap();
    assert!(std::fs::read_to_string(&svg).unwrap().contains("<svg"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn grid_without_title_has_exact_size() {
    let dir = tmp_dir("grid");
    let path = dir.join("g.png");
    let panels = vec![line_panel(), scatter_panel(), bars_panel()];
    render_png(&path, "", &panels, 2, (400, 300)).unwrap();
    check_png(&path, 800, 600);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn filled_rect_interior_has_its_color() {
    let color = Rgb(200, 30, 40);
    let panel = Panel {
        x_range: Some((0.0, 10.0)),
        y_range: Some((0.0, 10.0)),
        rects: vec![Rect::new(2.0, 2.0, 8.0, 8.0, color)],
        ..Panel::default()
    };
    let (buf, (w, h)) = render_rgb("", std::slice::from_ref(&panel), 1, (600, 450)).unwrap();
    assert_eq!(buf.len(), (w * h * 3) as usize);
    let px = |x: u32, y: u32| {
        let i = ((y * w + x) * 3) as usize;
        Rgb(buf[i], buf[i + 1], buf[i + 2])
    };
    // Map data coordinates to pixels with the panel's own layout.
    let fonts = Fonts::for_panel(450);
    let th = 0; // no figure title: no title row
    let l = layout(&panel, &fonts, (600, 450));
    let left = (MARGIN + l.y_label_area) as f64;
    let right = (600 - MARGIN_RIGHT) as f64;
    let top = (th + MARGIN) as f64;
    let bottom = (th + 450 - MARGIN - l.x_label_area) as f64;
    let to_px = |x: f64, y: f64| {
        let fx = (x - l.xr.0) / (l.xr.1 - l.xr.0);
        let fy = (y - l.yr.0) / (l.yr.1 - l.yr.0);
        (
            (left + fx * (right - left)).round() as u32,
            (bottom - fy * (bottom - top)).round() as u32,
        )
    };
    let mut checked = 0;
    for x in [2.3, 3.0, 5.0, 7.0, 7.7] {
        for y in [2.3, 3.0, 5.0, 7.0, 7.7] {
            let (px_x, px_y) = to_px(x, y);
            assert_eq!(
                px(px_x, px_y),
                color,
                "data ({x}, {y}) at pixel ({px_x}, {px_y})"
            );
            checked += 1;
        }
    }
    for (x, y) in [(1.5, 1.5), (8.5, 8.5), (1.5, 5.0), (5.0, 9.0)] {
        let (px_x, px_y) = to_px(x, y);
        assert_ne!(
            px(px_x, px_y),
            color,
            "data ({x}, {y}) is outside the rectangle"
        );
    }
    assert_eq!(checked, 25);
    assert_eq!(px(w - 2, 2), Rgb(255, 255, 255));
}

#[test]
fn non_finite_data_does_not_panic() {
    let dir = tmp_dir("nan");
    let nan = f64::NAN;
    let inf = f64::INFINITY;
    let panel = Panel {
        title: "nan".into(),
        series: vec![
            Series::line(
                "a",
                &[0.0, nan, 2.0, 3.0, inf],
                &[1.0, 2.0, nan, 4.0, 5.0],
                Rgb::BLUE,
                2,
            ),
            Series::points("b", &[nan, nan], &[nan, nan], Rgb::RED, 3),
            Series::line("empty", &[], &[], Rgb::GREEN, 1),
            Series::line("ragged", &[1.0, 2.0, 3.0], &[1.0], Rgb::GREEN, 1),
        ],
        bands: vec![
            Band::curve(
                "band",
                &[0.0, 1.0, nan, 3.0],
                &[0.0, nan, 1.0, 1.0],
                &[1.0, 2.0, 2.0, inf],
                Rgb::BLUE,
            ),
            Band::tube(
                "tube",
                &[0.0, 1.0, 2.0],
                &[0.0, nan, 1.0],
                &[0.1, 0.1, nan],
                &[0.1; 3],
                2.0,
                Rgb::RED,
            ),
        ],
        rects: vec![Rect::new(nan, 0.0, 1.0, 1.0, Rgb::BLACK)],
        markers: vec![Marker::cross(nan, 1.0, "m", Rgb::BLACK)],
        ref_lines: vec![RefLine::vertical(nan, "r", Rgb::BLACK)],
        x_range: Some((nan, 1.0)),
        ..Panel::default()
    };
    let all_nan = Panel {
        series: vec![Series::line("x", &[nan], &[nan], Rgb::BLUE, 1)],
        bars: Some(Bars {
            categories: vec!["a".into(), "b".into()],
            groups: vec![BarGroup {
                label: "g".into(),
                values: vec![nan, inf, 1.0],
                color: Rgb::BLUE,
            }],
        }),
        y_range: Some((3.0, 3.0)),
        ..Panel::default()
    };
    let path = dir.join("nan.png");
    render_png(&path, "nan", &[panel, all_nan], 2, (600, 450)).unwrap();
    check_png(&path, 1200, 450 + title_height(450));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn bad_figure_arguments_are_errors() {
    let dir = tmp_dir("bad");
    let p = dir.join("x.png");
    assert!(render_png(&p, "", &[], 1, (600, 450)).is_err());
    assert!(render_png(&p, "", &[Panel::default()], 0, (600, 450)).is_err());
    assert!(render_png(&p, "", &[Panel::default()], 1, (0, 450)).is_err());
    assert!(!p.exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn nice_ticks_are_round() {
    let (t, d) = nice_ticks(0.0, 1.0, 5);
    assert_eq!(t, vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
    assert_eq!(d, 1);
    assert_eq!(fmt_tick(t[3], d), "0.6");
    assert_eq!(fmt_tick(-0.0, 2), "0.00");
    let (t, _) = nice_ticks(-0.5, 19.5, 10);
    assert_eq!(t.first(), Some(&0.0));
    assert_eq!(t.last(), Some(&18.0));
    // Steps of 2.5 x 10^k: one more decimal than 10^k below 10, none above.
    let (t, d) = nice_ticks(0.0, 100.0, 4);
    assert_eq!(t, vec![0.0, 25.0, 50.0, 75.0, 100.0]);
    assert_eq!((d, fmt_tick(t[1], d)), (0, "25".to_string()));
    let (t, d) = nice_ticks(0.0, 1.0, 4);
    assert_eq!((d, fmt_tick(t[1], d)), (2, "0.25".to_string()));
}

/// Particle task: moving wall with a hole, start, goal, mean, ±2σ band
/// and a few samples, for environment `(xc, yc, xg, yg)`.
fn particle_panel(k: usize, (xc, yc, xg, yg): (f64, f64, f64, f64)) -> Panel {
    let t = linspace(0.0, 1.0, 200);
    // A path through the hole: two smooth halves.
    let (sx, sy) = (0.5, 5.0);
    let mx: Vec<f64> = t.iter().map(|t| sx + (xg - sx) * t).collect();
    let my: Vec<f64> = t
        .iter()
        .map(|&t| {
            let a = ((mx_at(t, sx, xg) - sx) / (xc - sx)).clamp(0.0, 1.0);
            let b = ((mx_at(t, sx, xg) - xc) / (xg - xc)).clamp(0.0, 1.0);
            let s = |u: f64| u * u * (3.0 - 2.0 * u);
            if mx_at(t, sx, xg) <= xc {
                sy + (yc - sy) * s(a)
            } else {
                yc + (yg - yc) * s(b)
            }
        })
        .collect();
    let sd: Vec<f64> = t
        .iter()
        .map(|t| 0.05 + 0.4 * (std::f64::consts::PI * t).sin().powi(2))
        .collect();
    let samples: Vec<(Vec<f64>, Vec<f64>)> = (0..8)
        .map(|j| {
            let b = noise(j + 31 * k) * 2.0;
            (
                mx.clone(),
                my.iter().zip(&sd).map(|(m, s)| m + b * s).collect(),
            )
        })
        .collect();
    let c = Rgb::palette(k);
    Panel {
        title: format!("environment {k}"),
        x_label: "x".into(),
        y_label: "y".into(),
        x_range: Some((0.0, 10.0)),
        y_range: Some((0.0, 10.0)),
        equal_aspect: true,
        rects: vec![
            Rect {
                label: "wall".into(),
                ..Rect::new(xc - 1.0, 0.0, xc + 1.0, yc - 1.0, Rgb::DARK_GRAY)
            },
            Rect::new(xc - 1.0, yc + 1.0, xc + 1.0, 10.0, Rgb::DARK_GRAY),
        ],
        bands: vec![Band::tube("±2σ", &mx, &my, &vec![0.0; 200], &sd, 2.0, c)],
        series: vec![
            Series::many("samples", &samples, c, Style::Line { width: 1 }).with_alpha(0.35),
            Series::line("mean", &mx, &my, c, 3),
        ],
        markers: vec![
            Marker::cross(sx, sy, "start", Rgb::BLACK),
            Marker::circle(xg, yg, "goal", Rgb::RED),
            Marker {
                shape: MarkerShape::Ring,
                ..Marker::circle(xc, yc, "", Rgb::GREEN)
            },
        ],
        legend: Some(LegendPos::LowerRight),
        ..Panel::default()
    }
}

fn mx_at(t: f64, sx: f64, xg: f64) -> f64 {
    sx + (xg - sx) * t
}

/// Renders one figure of each kind to `temp_dir()/proguide-plot-gallery/`
/// for looking at.
#[test]
fn demo_gallery() {
    let dir = std::env::temp_dir().join("proguide-plot-gallery");
    let size = (600, 450);
    render_png(
        &dir.join("lines.png"),
        "Line plot",
        &[line_panel()],
        1,
        size,
    )
    .unwrap();
    render_png(
        &dir.join("fig3_scatter.png"),
        "Fig. 3: samples before/after",
        &[scatter_panel()],
        1,
        size,
    )
    .unwrap();
    render_png(
        &dir.join("fig4.png"),
        "Fig. 4: trajectory through a window",
        &[trajectory_panel(), bars_panel()],
        2,
        size,
    )
    .unwrap();
    render_png(
        &dir.join("learning_curves.png"),
        "Learning curves",
        &learning_panels(),
        3,
        size,
    )
    .unwrap();
    let envs = [
        (3.0, 7.0, 8.0, 2.0),
        (5.0, 2.5, 9.0, 8.0),
        (6.5, 5.0, 9.5, 5.0),
        (4.0, 8.5, 7.0, 1.0),
    ];
    let panels: Vec<Panel> = envs
        .iter()
        .enumerate()
        .map(|(k, e)| particle_panel(k, *e))
        .collect();
    render_png(
        &dir.join("particle.png"),
        "Particle task: inferred ProMPs",
        &panels,
        2,
        (500, 500),
    )
    .unwrap();
    // A learning curve as a band (running min/max) with its running mean.
    let ys: Vec<f64> = (0..300)
        .map(|i| (-(i as f64) / 80.0).exp() + 0.2 * noise(i))
        .collect();
    let xs: Vec<f64> = (0..300).map(|i| i as f64).collect();
    let mean = proguide::selfimprove::running_mean(&ys, 50);
    let lo: Vec<f64> = mean.iter().map(|m| m - 0.15).collect();
    let hi: Vec<f64> = mean.iter().map(|m| m + 0.15).collect();
    let band_panel = Panel {
        title: "band".into(),
        x_label: "inference".into(),
        y_label: "end error".into(),
        bands: vec![Band::curve("±0.15", &xs, &lo, &hi, Rgb::PURPLE)],
        series: vec![Series::line("running mean", &xs, &mean, Rgb::PURPLE, 2)],
        ref_lines: vec![RefLine::horizontal(0.1, "success threshold", Rgb::RED)],
        ..Panel::default()
    };
    render_png(&dir.join("band.png"), "", &[band_panel], 1, size).unwrap();
    for f in [
        "lines",
        "fig3_scatter",
        "fig4",
        "learning_curves",
        "particle",
        "band",
    ] {
        assert!(dir.join(format!("{f}.png")).exists());
    }
}

#[test]
fn the_legend_goes_to_the_corner_the_drawing_leaves_free() {
    let mut p = Panel {
        x_range: Some((0.0, 1.0)),
        y_range: Some((0.0, 1.0)),
        ..Panel::default()
    };
    // A dense diagonal from the lower left to the upper right leaves the
    // other two corners free; a marker in the upper left sends it lower right.
    let xs: Vec<f64> = (0..=1000).map(|i| i as f64 / 1000.0).collect();
    p.series.push(Series::line("path", &xs, &xs, Rgb::BLACK, 1));
    assert_eq!(p.emptiest_legend_corner(0.4, 0.3), LegendPos::UpperLeft);
    p.markers.push(Marker::cross(0.1, 0.9, "start", Rgb::GREEN));
    assert_eq!(p.emptiest_legend_corner(0.4, 0.3), LegendPos::LowerRight);
    // A band (a disk in the lower right) counts too: all three taken, the
    // sparse corner wins over the dense one.
    let (cx, cy): (Vec<f64>, Vec<f64>) = (0..64)
        .map(|k| {
            let a = k as f64 * std::f64::consts::TAU / 64.0;
            (0.85 + 0.1 * a.cos(), 0.15 + 0.1 * a.sin())
        })
        .unzip();
    p.bands.push(Band::polygon("", &cx, &cy, Rgb::GRAY));
    assert_ne!(p.emptiest_legend_corner(0.4, 0.3), LegendPos::LowerRight);
    // Without fixed ranges the position stays.
    p.x_range = None;
    p.legend = Some(LegendPos::LowerLeft);
    assert_eq!(p.emptiest_legend_corner(0.4, 0.3), LegendPos::LowerLeft);
}
