//! A reader of the SVG that plotters' SVG backend writes (one element a line: `<polyline … points="x,y …"/>`,
//! `<circle cx=… cy=…/>`, `<text …>label</text>`), enough to check what a figure plots.

use std::collections::HashMap;

/// One element: its tag, attributes and (for `<text>`) its content.
#[derive(Debug, Clone)]
pub struct Element {
    pub tag: String,
    pub attrs: HashMap<String, String>,
    pub text: String,
}

impl Element {
    pub fn attr(&self, key: &str) -> &str {
        self.attrs.get(key).map(String::as_str).unwrap_or("")
    }

    /// The points of a polyline, in pixels.
    pub fn points(&self) -> Vec<(f64, f64)> {
        self.attr("points")
            .split_whitespace()
            .map(|p| {
                let (x, y) = p.split_once(',').expect("x,y");
                (x.parse().expect("x"), y.parse().expect("y"))
            })
            .collect()
    }

    /// The centre of a circle, in pixels.
    pub fn center(&self) -> (f64, f64) {
        (
            self.attr("cx").parse().expect("cx"),
            self.attr("cy").parse().expect("cy"),
        )
    }
}

fn unescape(s: &str) -> String {
    s.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

/// Every element of `svg`, in document order. Panics on text that is not well-formed tags.
pub fn parse(svg: &str) -> Vec<Element> {
    let mut out = Vec::new();
    let mut rest = svg;
    while let Some(start) = rest.find('<') {
        let end = rest[start..].find('>').expect("unclosed tag") + start;
        let inner = &rest[start + 1..end];
        rest = &rest[end + 1..];
        if inner.starts_with('/') || inner.starts_with('?') || inner.starts_with('!') {
            continue;
        }
        let inner = inner.trim_end_matches('/');
        let (tag, mut attrs_text) = inner.split_once(' ').unwrap_or((inner, ""));
        let mut attrs = HashMap::new();
        while let Some(eq) = attrs_text.find("=\"") {
            let key = attrs_text[..eq].trim().to_string();
            let value_end = attrs_text[eq + 2..].find('"').expect("unterminated attribute") + eq + 2;
            attrs.insert(key, unescape(&attrs_text[eq + 2..value_end]));
            attrs_text = &attrs_text[value_end + 1..];
        }
        let text = if tag == "text" {
            let close = rest.find("</text>").expect("unclosed text");
            let t = unescape(rest[..close].trim());
            rest = &rest[close..];
            t
        } else {
            String::new()
        };
        out.push(Element {
            tag: tag.to_string(),
            attrs,
            text,
        });
    }
    out
}

/// The contents of every `<text>` element.
pub fn texts(elements: &[Element]) -> Vec<&str> {
    elements
        .iter()
        .filter(|e| e.tag == "text")
        .map(|e| e.text.as_str())
        .collect()
}

/// Polylines drawn in `color` (`#RRGGBB`) with at least `min_points` points.
pub fn polylines<'a>(elements: &'a [Element], color: &str, min_points: usize) -> Vec<&'a Element> {
    elements
        .iter()
        .filter(|e| e.tag == "polyline" && e.attr("stroke") == color && e.points().len() >= min_points)
        .collect()
}

/// Centres of the filled circles drawn in `color`.
pub fn dots(elements: &[Element], color: &str) -> Vec<(f64, f64)> {
    elements
        .iter()
        .filter(|e| e.tag == "circle" && e.attr("fill") == color)
        .map(Element::center)
        .collect()
}

/// Least-squares line `pixel = a + b·value` through `pairs`, and its largest residual (px).
pub fn linear_fit(pairs: &[(f64, f64)]) -> (f64, f64, f64) {
    let n = pairs.len() as f64;
    let (mv, mp) = (
        pairs.iter().map(|p| p.0).sum::<f64>() / n,
        pairs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let svv: f64 = pairs.iter().map(|p| (p.0 - mv).powi(2)).sum();
    let svp: f64 = pairs.iter().map(|p| (p.0 - mv) * (p.1 - mp)).sum();
    let b = svp / svv;
    let a = mp - b * mv;
    let worst = pairs
        .iter()
        .map(|p| (p.1 - (a + b * p.0)).abs())
        .fold(0.0, f64::max);
    (a, b, worst)
}
