//! Reading back what plotters drew: polylines, tick labels and the plotting frame.
#![allow(dead_code)]

/// A polyline: stroke colour and integer pixel points.
#[derive(Debug, Clone)]
pub struct Polyline {
    pub stroke: String,
    pub dash: Option<String>,
    pub points: Vec<(f64, f64)>,
}

/// A text element: anchor point, `text-anchor`, content.
#[derive(Debug, Clone)]
pub struct Label {
    pub x: f64,
    pub y: f64,
    pub anchor: String,
    pub text: String,
    pub rotated: bool,
}

pub struct Svg {
    pub width: f64,
    pub height: f64,
    pub polylines: Vec<Polyline>,
    pub labels: Vec<Label>,
}

/// Parse an SVG document (fails on malformed XML).
pub fn parse(text: &str) -> Result<Svg, String> {
    let doc = roxmltree::Document::parse(text).map_err(|e| e.to_string())?;
    let root = doc.root_element();
    if root.tag_name().name() != "svg" {
        return Err(format!("root element is <{}>", root.tag_name().name()));
    }
    let num = |n: &roxmltree::Node, a: &str| -> f64 {
        n.attribute(a)
            .and_then(|v| v.parse().ok())
            .unwrap_or(f64::NAN)
    };
    let mut out = Svg {
        width: num(&root, "width"),
        height: num(&root, "height"),
        polylines: Vec::new(),
        labels: Vec::new(),
    };
    for n in doc.descendants() {
        match n.tag_name().name() {
            "polyline" => {
                let pts = n
                    .attribute("points")
                    .unwrap_or("")
                    .split_whitespace()
                    .map(|p| {
                        let (x, y) = p.split_once(',').expect("x,y");
                        (x.parse().unwrap(), y.parse().unwrap())
                    })
                    .collect();
                out.polylines.push(Polyline {
                    stroke: n.attribute("stroke").unwrap_or("").to_string(),
                    dash: n.attribute("stroke-dasharray").map(str::to_string),
                    points: pts,
                });
            }
            "text" => out.labels.push(Label {
                x: num(&n, "x"),
                y: num(&n, "y"),
                anchor: n.attribute("text-anchor").unwrap_or("").to_string(),
                text: n.text().unwrap_or("").trim().to_string(),
                rotated: n.attribute("transform").is_some(),
            }),
            _ => {}
        }
    }
    Ok(out)
}

/// Least-squares line value = a + b·pixel through (pixel, value) pairs.
pub fn fit(pairs: &[(f64, f64)]) -> (f64, f64) {
    let n = pairs.len() as f64;
    let (sx, sy) = pairs.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / n, sy / n);
    let sxx: f64 = pairs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pairs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let b = sxy / sxx;
    (my - b * mx, b)
}

/// The plotting frame of the panel containing pixel column `x_in`: the y axis (vertical
/// axis polyline) and the x axis (horizontal one), both of colour `axes`.
pub fn frame(svg: &Svg, axes: &str, x_in: f64) -> (f64, f64, f64, f64) {
    let mut xr = None;
    let mut yr = None;
    for p in svg
        .polylines
        .iter()
        .filter(|p| p.stroke == axes && p.points.len() == 2)
    {
        let (a, b) = (p.points[0], p.points[1]);
        if a.0 == b.0 && (b.1 - a.1).abs() > 100.0 && a.0 <= x_in {
            // The rightmost y axis left of x_in.
            if xr.is_none_or(|(x0, _): (f64, f64)| a.0 > x0) {
                yr = Some((a.1.min(b.1), a.1.max(b.1)));
                xr = Some((a.0, f64::NAN));
            }
        }
    }
    let (x0, _) = xr.expect("a y axis");
    for p in svg
        .polylines
        .iter()
        .filter(|p| p.stroke == axes && p.points.len() == 2)
    {
        let (a, b) = (p.points[0], p.points[1]);
        if a.1 == b.1 && (b.0 - a.0).abs() > 100.0 && (a.0 - x0).abs() <= 2.0 {
            let (y0, y1) = yr.unwrap();
            return (a.0.min(b.0), a.0.max(b.0), y0, y1);
        }
    }
    panic!("no x axis next to the y axis at {x0}");
}

/// Pixel → data maps of the panel with frame `f`, from its numeric tick labels.
pub fn axis_maps(svg: &Svg, f: (f64, f64, f64, f64)) -> ((f64, f64), (f64, f64)) {
    let (x0, x1, y0, y1) = f;
    let xs: Vec<(f64, f64)> = svg
        .labels
        .iter()
        .filter(|l| {
            l.anchor == "middle" && !l.rotated && l.y > y1 && l.x >= x0 - 1.0 && l.x <= x1 + 1.0
        })
        .filter_map(|l| l.text.parse::<f64>().ok().map(|v| (l.x, v)))
        .collect();
    let ys: Vec<(f64, f64)> = svg
        .labels
        .iter()
        .filter(|l| {
            l.anchor == "end" && l.x < x0 && l.x > x0 - 80.0 && l.y >= y0 - 1.0 && l.y <= y1 + 1.0
        })
        .filter_map(|l| l.text.parse::<f64>().ok().map(|v| (l.y, v)))
        .collect();
    assert!(
        xs.len() >= 3 && ys.len() >= 3,
        "ticks: {} x, {} y",
        xs.len(),
        ys.len()
    );
    (fit(&xs), fit(&ys))
}
