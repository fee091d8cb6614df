//! RD plots like the paper's Fig. 10: one curve per rate point, one marker per pass, comparison
//! curves dashed on top. SVG and PNG, drawn with plotters; the PNG's text uses the bundled
//! DejaVu Sans (`assets/fonts`), so no system font is needed.

use super::EvalReport;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::sync::Once;

/// The bundled font, registered with plotters as "sans-serif".
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

pub(crate) fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        // The font is a fixed, known-good file: failing to parse it is a build defect.
        plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("bundled DejaVuSans.ttf does not parse"));
    });
}

/// One point of a curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvePoint {
    /// The x value (the rate column's).
    pub rate: f64,
    /// D1 PSNR, dB.
    pub d1_psnr: f64,
    /// D2 PSNR, dB, where the CSV has it.
    pub d2_psnr: Option<f64>,
}

/// One curve: a rate point's passes, or a comparison codec's points.
#[derive(Clone, Debug, PartialEq)]
pub struct Curve {
    /// The legend's label.
    pub label: String,
    /// The points, by rising rate.
    pub points: Vec<CurvePoint>,
    /// Drawn dashed with hollow markers.
    pub comparison: bool,
}

/// The curves of an eval report, rate in kbps.
pub fn curves_from_report(report: &EvalReport) -> Vec<Curve> {
    report
        .rate_points
        .iter()
        .map(|rp| Curve {
            label: rp.name.clone(),
            points: report
                .rows
                .iter()
                .filter(|r| r.rate_point == rp.name)
                .map(|r| CurvePoint { rate: r.kbps, d1_psnr: r.d1_psnr, d2_psnr: Some(r.d2_psnr) })
                .collect(),
            comparison: false,
        })
        .collect()
}

/// The rate columns a CSV may use, in the order they are looked for.
pub const RATE_COLUMNS: &[&str] = &["kbps", "total_bits", "bits", "rate", "bytes"];

/// Reads curves from a CSV: `ztmesh eval`'s `rd.csv` (one curve per `rate_point`) or any CSV
/// with a rate column and a `d1_psnr` (or `psnr`) column, one curve. `rate_column` picks the
/// rate column; by default the first of [`RATE_COLUMNS`] present. Returns the column used.
pub fn curves_from_csv(
    text: &str,
    label: &str,
    rate_column: Option<&str>,
    comparison: bool,
) -> Result<(String, Vec<Curve>), String> {
    let table = crate::io::csv::parse(text, label)?;
    let header = &table.header;
    let find = |n: &str| table.column(n);
    let rate_col = match rate_column {
        Some(c) => find(&c.to_ascii_lowercase()).ok_or(format!("{label}: no `{c}` column"))?,
        None => RATE_COLUMNS.iter().find_map(|c| find(c)).ok_or(format!("{label}: no rate column {RATE_COLUMNS:?}"))?,
    };
    let d1 = find("d1_psnr").or_else(|| find("psnr")).ok_or(format!("{label}: no d1_psnr or psnr column"))?;
    let d2 = find("d2_psnr");
    let group = find("rate_point");
    let mut curves: Vec<Curve> = Vec::new();
    for row in &table.rows {
        let num = |i: usize| {
            row.get(i)
                .and_then(|c| c.parse::<f64>().ok())
                .filter(|v| v.is_finite())
                .ok_or(format!("{label}: line {}: bad number in column {}", row.line, header[i]))
        };
        let p = CurvePoint { rate: num(rate_col)?, d1_psnr: num(d1)?, d2_psnr: d2.map(num).transpose()? };
        let name = match group {
            Some(g) => format!("{label} {}", row.get(g).unwrap_or("")),
            None => label.to_string(),
        };
        match curves.iter_mut().find(|c| c.label == name) {
            Some(c) => c.points.push(p),
            None => curves.push(Curve { label: name, points: vec![p], comparison }),
        }
    }
    if curves.is_empty() {
        return Err(format!("{label}: no rows"));
    }
    Ok((header[rate_col].clone(), curves))
}

/// Which PSNR a panel shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Panel {
    /// D1 PSNR against rate.
    D1,
    /// D2 PSNR against rate.
    D2,
}

const PALETTE: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

/// Axis labels without float noise: 1200, 12.5, 0.125.
fn format_rate(v: f64) -> String {
    if v.abs() >= 100.0 {
        format!("{v:.0}")
    } else if v.abs() >= 1.0 {
        format!("{v:.1}")
    } else {
        format!("{v:.3}")
    }
}

fn value(p: &CurvePoint, panel: Panel) -> Option<f64> {
    match panel {
        Panel::D1 => Some(p.d1_psnr),
        Panel::D2 => p.d2_psnr,
    }
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    curves: &[Curve],
    panel: Panel,
    title: &str,
    rate_label: &str,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| format!("plot: {e}");
    let pts: Vec<(f64, f64)> =
        curves.iter().flat_map(|c| c.points.iter().filter_map(|p| Some((p.rate, value(p, panel)?)))).collect();
    let positive: Vec<f64> = pts.iter().map(|p| p.0).filter(|&r| r > 0.0).collect();
    if positive.is_empty() {
        return Err("plot: no point with a positive rate".into());
    }
    let (x0, x1) = positive.iter().fold((f64::MAX, f64::MIN), |(a, b), &r| (a.min(r), b.max(r)));
    let xpad = ((x1 - x0) * 0.05).max(x1 * 0.01);
    let (y0, y1) = pts.iter().fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let pad = ((y1 - y0) * 0.05).max(0.5);
    let name = match panel {
        Panel::D1 => "D1 PSNR (dB)",
        Panel::D2 => "D2 PSNR (dB)",
    };
    let mut chart = ChartBuilder::on(area)
        .caption(format!("{title}: {name}"), ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d((x0 - xpad).max(0.0)..(x1 + xpad), (y0 - pad)..(y1 + pad))
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(rate_label)
        .y_desc(name)
        .label_style(("sans-serif", 14))
        .x_label_formatter(&|v| format_rate(*v))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .light_line_style(BLACK.mix(0.04))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(err)?;
    for (i, c) in curves.iter().enumerate() {
        let color = PALETTE[i % PALETTE.len()];
        let line: Vec<(f64, f64)> =
            c.points.iter().filter_map(|p| Some((p.rate, value(p, panel)?))).filter(|p| p.0 > 0.0).collect();
        if line.is_empty() {
            continue;
        }
        let style = color.stroke_width(2);
        let series = if c.comparison {
            chart.draw_series(DashedLineSeries::new(line.clone(), 8, 5, style)).map_err(err)?
        } else {
            chart.draw_series(LineSeries::new(line.clone(), style)).map_err(err)?
        };
        series
            .label(c.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 22, y)], color.stroke_width(2)));
        let filled = !c.comparison;
        chart
            .draw_series(line.iter().map(|&p| {
                if filled { Circle::new(p, 4, color.filled()) } else { Circle::new(p, 4, color.stroke_width(2)) }
            }))
            .map_err(err)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font(("sans-serif", 14))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .draw()
        .map_err(err)?;
    Ok(())
}

fn draw<DB: DrawingBackend>(
    root: DrawingArea<DB, Shift>,
    curves: &[Curve],
    title: &str,
    rate_label: &str,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(|e| format!("plot: {e}"))?;
    let has_d2 = curves.iter().any(|c| c.points.iter().any(|p| p.d2_psnr.is_some()));
    if has_d2 {
        let (w, _) = root.dim_in_pixel();
        let (a, b) = root.split_horizontally(w / 2);
        draw_panel(&a, curves, Panel::D1, title, rate_label)?;
        draw_panel(&b, curves, Panel::D2, title, rate_label)?;
    } else {
        draw_panel(&root, curves, Panel::D1, title, rate_label)?;
    }
    root.present().map_err(|e| format!("plot: {e}"))
}

/// The plot as an SVG document.
pub fn svg(curves: &[Curve], title: &str, rate_label: &str, size: (u32, u32)) -> Result<String, String> {
    register_font();
    let mut out = String::new();
    draw(SVGBackend::with_string(&mut out, size).into_drawing_area(), curves, title, rate_label)?;
    Ok(out)
}

/// The plot as a PNG file.
pub fn png(curves: &[Curve], title: &str, rate_label: &str, size: (u32, u32)) -> Result<Vec<u8>, String> {
    register_font();
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    draw(BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area(), curves, title, rate_label)?;
    super::render::encode_png(&super::render::Image { width: size.0, height: size.1, rgb })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn curves() -> Vec<Curve> {
        let mk = |label: &str, s: f64, comparison| Curve {
            label: label.into(),
            points: (1..=5)
                .map(|k| CurvePoint {
                    rate: s * k as f64 * 100.0,
                    d1_psnr: 50.0 + 4.0 * k as f64,
                    d2_psnr: Some(54.0 + 4.0 * k as f64),
                })
                .collect(),
            comparison,
        };
        vec![mk("r1", 1.0, false), mk("r2", 2.0, false), mk("anchor", 1.5, true)]
    }

    #[test]
    fn svg_has_every_curve_and_label() {
        let s = svg(&curves(), "test", "kbps", (900, 400)).unwrap();
        assert!(s.starts_with("<svg"), "{}", &s[..40]);
        for label in ["r1", "r2", "anchor", "D1 PSNR (dB)", "D2 PSNR (dB)", "kbps"] {
            assert!(s.contains(label), "missing {label}");
        }
        // 3 curves × 2 panels, plus the markers.
        assert!(s.matches("<circle").count() >= 30);
    }

    #[test]
    fn png_renders_text_and_lines() {
        let bytes = png(&curves(), "test", "kbps", (640, 320)).unwrap();
        let dec = ::png::Decoder::new(std::io::Cursor::new(bytes));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (640, 320));
        let px = &buf[..info.buffer_size()];
        // The palette's first colour (r1's curve) and dark text pixels are both present.
        let has = |c: [u8; 3]| px.chunks(3).any(|p| p == c);
        assert!(has([31, 119, 180]));
        assert!(px.chunks(3).filter(|p| p.iter().all(|&v| v < 60)).count() > 200, "no text or axes drawn");
    }

    #[test]
    fn csv_groups_rate_points() {
        let text = "rate_point,pass,kbps,total_bits,d1_psnr,d2_psnr\nr1,1,10,100,50,52\nr1,2,20,200,55,57\nr2,1,30,300,60,62\n";
        let (col, c) = curves_from_csv(text, "ours", None, false).unwrap();
        assert_eq!(col, "kbps");
        assert_eq!(c.len(), 2);
        assert_eq!(c[0].label, "ours r1");
        assert_eq!(c[0].points[1], CurvePoint { rate: 20.0, d1_psnr: 55.0, d2_psnr: Some(57.0) });
        let (col, c) = curves_from_csv("bits,psnr\n5,30\n9,33\n", "hevc", Some("bits"), true).unwrap();
        assert_eq!((col.as_str(), c.len(), c[0].points[0].d2_psnr), ("bits", 1, None));
        assert!(curves_from_csv("bits,psnr\n5,x\n", "b", None, true).unwrap_err().contains("line 2"));
        assert!(curves_from_csv("a,b\n", "b", None, true).is_err());
        assert!(curves_from_csv(text, "b", Some("nope"), true).is_err());
    }
}
