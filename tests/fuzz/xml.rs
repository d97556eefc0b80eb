//! Mutations of an MJCF file, on its text: a small scanner finds the elements and their
//! attributes (byte ranges), and each mutation rewrites one range. The text stays well formed
//! (values never get quotes or angle brackets), except for the rare cut of the whole file.

use std::ops::Range;

use super::num::{NumOp, Rng, mjcf_text};

/// An element: its tag name, its whole text (children included) and its attributes.
struct Elem {
    name: String,
    range: Range<usize>,
    attrs: Vec<Attr>,
}

/// An attribute: its name and the byte range of its value (inside the quotes); `whole` also
/// covers the name, the `=` and the quotes, with the white space before.
struct Attr {
    name: String,
    value: Range<usize>,
    whole: Range<usize>,
}

/// Elements in document order (the root first).
fn scan(t: &str) -> Vec<Elem> {
    let b = t.as_bytes();
    let (mut out, mut open): (Vec<Elem>, Vec<usize>) = (Vec::new(), Vec::new());
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        let rest = &t[i..];
        let skip = |end: &str| rest.find(end).map_or(b.len(), |k| i + k + end.len());
        if rest.starts_with("<!--") {
            i = skip("-->");
        } else if rest.starts_with("<?") {
            i = skip("?>");
        } else if rest.starts_with("</") {
            i = skip(">");
            if let Some(e) = open.pop() {
                out[e].range.end = i;
            }
        } else {
            let (elem, end, closed) = start_tag(t, i);
            out.push(elem);
            if !closed {
                open.push(out.len() - 1);
            }
            i = end;
        }
    }
    out
}

/// The start tag at `i`: the element (its range ending at the tag's end), where the tag ends
/// and whether it closes itself (`/>`).
fn start_tag(t: &str, i: usize) -> (Elem, usize, bool) {
    let b = t.as_bytes();
    let is_name = |c: u8| c.is_ascii_alphanumeric() || c == b'_' || c == b'-' || c == b':';
    let mut j = i + 1;
    while j < b.len() && is_name(b[j]) {
        j += 1;
    }
    let name = t[i + 1..j].to_string();
    let mut attrs = Vec::new();
    loop {
        let ws = j;
        while j < b.len() && b[j].is_ascii_whitespace() {
            j += 1;
        }
        if j >= b.len() || b[j] == b'>' || t[j..].starts_with("/>") {
            let closed = j < b.len() && b[j] == b'/';
            let end = (j + if closed { 2 } else { 1 }).min(b.len());
            let elem = Elem {
                name,
                range: i..end,
                attrs,
            };
            return (elem, end, closed);
        }
        let k = j;
        while j < b.len() && b[j] != b'=' && !b[j].is_ascii_whitespace() {
            j += 1;
        }
        let aname = t[k..j].to_string();
        while j < b.len() && b[j] != b'"' && b[j] != b'\'' {
            j += 1;
        }
        let q = b.get(j).copied().unwrap_or(b'"');
        let v0 = (j + 1).min(b.len());
        let v1 = t[v0..].find(q as char).map_or(b.len(), |e| v0 + e);
        j = (v1 + 1).min(b.len());
        attrs.push(Attr {
            name: aname,
            value: v0..v1,
            whole: ws..j,
        });
    }
}

/// The numbers of an attribute value: byte ranges (within the value) of the tokens between
/// spaces, commas and `=` that parse as a number and hold a digit (so names like `m1_arm2`
/// and words like `inf` are not numbers).
fn numbers(v: &str) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start = None;
    for (i, c) in v.char_indices().chain(std::iter::once((v.len(), ' '))) {
        let delim = c.is_whitespace() || c == ',' || c == '=';
        match (delim, start) {
            (true, Some(s)) => {
                let tok = &v[s..i];
                if tok.bytes().any(|c| c.is_ascii_digit()) && tok.parse::<f64>().is_ok() {
                    out.push(s..i);
                }
                start = None;
            }
            (false, None) => start = Some(i),
            _ => {}
        }
    }
    out
}

/// Attributes whose numbers place or size geometry (on geom, body, joint and site elements).
const GEOMETRIC: [&str; 9] = [
    "pos",
    "size",
    "fromto",
    "euler",
    "quat",
    "axisangle",
    "xyaxes",
    "zaxis",
    "axis",
];

/// Attributes whose numbers are lengths (positions and sizes), which the loader takes up to
/// `bfa::mjcf::MAX_LENGTH` in magnitude.
const LENGTHS: [&str; 3] = ["pos", "size", "fromto"];

/// One applied mutation: what it did (for the failure message) and whether it wrote into
/// geometry a number the loader must refuse: a non-finite one, or a length (position, size)
/// beyond `bfa::mjcf::MAX_LENGTH`.
pub struct Change {
    pub what: String,
    pub nonfinite_geometry: bool,
    /// The mutated attribute as now written (`size="5e153 0.15 0.2"`): the flag above holds
    /// only while the final text still has it (a later mutation may remove the element).
    pub written: String,
}

/// `elem 'name'` or `elem #k`, for messages.
fn label(t: &str, e: &Elem, k: usize) -> String {
    match e.attrs.iter().find(|a| a.name == "name") {
        Some(a) => format!("<{} name=\"{}\">", e.name, &t[a.value.clone()]),
        None => format!("<{}> #{k}", e.name),
    }
}

/// Replace `r` of `t` with `with`.
fn splice(t: &mut String, r: Range<usize>, with: &str) {
    t.replace_range(r, with);
}

/// Apply one random mutation to the model text `t`.
pub fn mutate(t: &mut String, rng: &mut Rng) -> Change {
    let elems = scan(t);
    // (element, attribute) pairs; numeric ones separately.
    let attrs: Vec<(usize, usize)> = elems
        .iter()
        .enumerate()
        .skip(1)
        .flat_map(|(e, el)| (0..el.attrs.len()).map(move |a| (e, a)))
        .collect();
    let numeric: Vec<(usize, usize)> = attrs
        .iter()
        .copied()
        .filter(|&(e, a)| !numbers(&t[elems[e].attrs[a].value.clone()]).is_empty())
        .collect();
    let kind = rng.below(100);
    if kind < 45 && !numeric.is_empty() {
        let (e, a) = *rng.pick(&numeric);
        return perturb(t, &elems, e, a, rng);
    }
    if kind < 51 && !numeric.is_empty() {
        let (e, a) = *rng.pick(&numeric);
        return cut_array(t, &elems, e, a, rng);
    }
    if kind < 55 && !attrs.is_empty() {
        // Emptied: MuJoCo's XML reader aborted on a `<connect>` anchor of "" or " ".
        let (e, a) = *rng.pick(&attrs);
        let (el, at) = (&elems[e], &elems[e].attrs[a]);
        let new_value = *rng.pick(&["", " ", "\t", "  "]);
        let what = format!(
            "{} {}: \"{}\" -> {new_value:?} (emptied)",
            label(t, el, e),
            at.name,
            &t[at.value.clone()]
        );
        splice(t, at.value.clone(), new_value);
        return plain(what);
    }
    if kind < 68 && !attrs.is_empty() {
        let (e, a) = *rng.pick(&attrs);
        let (el, at) = (&elems[e], &elems[e].attrs[a]);
        let what = format!("{} attribute {} deleted", label(t, el, e), at.name);
        splice(t, at.whole.clone(), "");
        return plain(what);
    }
    if kind < 80 && !attrs.is_empty() {
        let (e, a) = *rng.pick(&attrs);
        return swap_type(t, &elems, e, a, rng);
    }
    if elems.len() > 1 && kind < 97 {
        let e = 1 + rng.below(elems.len() - 1);
        let el = &elems[e];
        let text = t[el.range.clone()].to_string();
        let what = label(t, el, e);
        if kind < 90 {
            t.insert_str(el.range.end, &format!("\n{text}"));
            return plain(format!("{what} duplicated"));
        }
        splice(t, el.range.clone(), "");
        return plain(format!("{what} removed"));
    }
    let at = rng.below(t.len().max(1));
    let at = (0..=at).rev().find(|&k| t.is_char_boundary(k)).unwrap_or(0);
    t.truncate(at);
    plain(format!("file cut after byte {at}"))
}

fn plain(what: String) -> Change {
    Change {
        what,
        nonfinite_geometry: false,
        written: String::new(),
    }
}

/// One number of attribute `a` of element `e` perturbed.
fn perturb(t: &mut String, elems: &[Elem], e: usize, a: usize, rng: &mut Rng) -> Change {
    let (el, at) = (&elems[e], &elems[e].attrs[a]);
    let value = t[at.value.clone()].to_string();
    let nums = numbers(&value);
    let r = rng.pick(&nums).clone();
    let x: f64 = value[r.clone()].parse().expect("a number");
    let op = NumOp::random(rng);
    let y = op.apply(x);
    let new_value = format!(
        "{}{}{}",
        &value[..r.start],
        mjcf_text(y, rng),
        &value[r.end..]
    );
    let what = format!(
        "{} {}: \"{value}\" -> \"{new_value}\" ({op:?})",
        label(t, el, e),
        at.name
    );
    let geometric = matches!(el.name.as_str(), "geom" | "body" | "joint" | "site")
        && GEOMETRIC.contains(&at.name.as_str())
        && !(el.name == "site" && at.name == "size");
    splice(t, at.value.clone(), &new_value);
    let too_long = LENGTHS.contains(&at.name.as_str()) && y.abs() > bfa::mjcf::MAX_LENGTH;
    Change {
        what,
        nonfinite_geometry: geometric && (!y.is_finite() || too_long),
        written: format!("{}=\"{new_value}\"", at.name),
    }
}

/// The numbers of attribute `a` cut after the k-th (everything after it goes), or one more
/// number appended.
fn cut_array(t: &mut String, elems: &[Elem], e: usize, a: usize, rng: &mut Rng) -> Change {
    let (el, at) = (&elems[e], &elems[e].attrs[a]);
    let value = t[at.value.clone()].to_string();
    let nums = numbers(&value);
    let new_value = if rng.chance(0.25) {
        format!("{value} {}", &value[rng.pick(&nums).clone()])
    } else {
        let k = rng.below(nums.len());
        value[..nums[k].start]
            .trim_end_matches([' ', ','])
            .to_string()
    };
    let what = format!(
        "{} {}: \"{value}\" -> \"{new_value}\" (array cut or grown)",
        label(t, el, e),
        at.name
    );
    splice(t, at.value.clone(), &new_value);
    plain(what)
}

/// MJCF type names, to swap one for another.
const TYPES: [&str; 11] = [
    "hinge",
    "ball",
    "slide",
    "free",
    "box",
    "sphere",
    "capsule",
    "cylinder",
    "plane",
    "ellipsoid",
    "mesh",
];

/// Attribute `a` given a value of another type: a word for a number, a number for a word,
/// another type name for a `type`.
fn swap_type(t: &mut String, elems: &[Elem], e: usize, a: usize, rng: &mut Rng) -> Change {
    let (el, at) = (&elems[e], &elems[e].attrs[a]);
    let value = t[at.value.clone()].to_string();
    let new_value = if at.name == "type" {
        rng.pick(&TYPES).to_string()
    } else if !numbers(&value).is_empty() {
        rng.pick(&["abc", "", "1 x 2", "true", "0x10", "1,,2", "--1", " "])
            .to_string()
    } else {
        rng.pick(&["3", "0.5", "-1", "0", "1e400"]).to_string()
    };
    let what = format!(
        "{} {}: \"{value}\" -> \"{new_value}\" (type swapped)",
        label(t, el, e),
        at.name
    );
    splice(t, at.value.clone(), &new_value);
    plain(what)
}

/// The model text with a box obstacle `fuzz_spike` of half size `half` at `pos`, added at the
/// end of the world body: a copy of a model whose plan passes through an obstacle, so every
/// base plan has a replay with contacts to compare a mutated plan's verdict with.
pub fn with_spike(t: &str, pos: [f64; 3], half: f64) -> String {
    let at = t.rfind("</worldbody>").expect("a worldbody");
    let geom = format!(
        "  <geom name=\"fuzz_spike\" type=\"box\" pos=\"{} {} {}\" size=\"{half} {half} {half}\"/>\n  ",
        pos[0], pos[1], pos[2]
    );
    let mut s = t.to_string();
    s.insert_str(at, &geom);
    s
}

/// The lines of `b` that are not lines of `a` (at most `max`), for the failure message.
pub fn changed_lines(a: &str, b: &str, max: usize) -> Vec<String> {
    let old: std::collections::HashSet<&str> = a.lines().collect();
    b.lines()
        .filter(|l| !old.contains(l))
        .take(max)
        .map(|l| l.trim().to_string())
        .collect()
}

#[test]
fn the_scanner_finds_attributes_and_numbers() {
    let t = r#"<a x="1 2"><!-- c --><b name="n" v="m1_arm2 3e-2,4"/></a>"#;
    let e = scan(t);
    assert_eq!(e.len(), 2);
    assert_eq!(e[0].range, 0..t.len());
    assert_eq!(&t[e[1].attrs[1].value.clone()], "m1_arm2 3e-2,4");
    let v = "m1_arm2 3e-2,4 inf when=0.3";
    let n: Vec<&str> = numbers(v).into_iter().map(|r| &v[r]).collect();
    assert_eq!(n, ["3e-2", "4", "0.3"]);
}
