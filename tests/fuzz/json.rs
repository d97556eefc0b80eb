//! Mutations of a plan file, on its JSON tree: numbers perturbed (one, a whole qpos column,
//! a ball quaternion scaled), keys deleted, array elements duplicated, values of another
//! type, arrays cut. Non-finite numbers, which JSON cannot hold, are written as the tokens a
//! careless writer would put there (`NaN`, `Infinity`, `1e999`).

use serde_json::Value;

use super::num::{NumOp, Rng, json_nonfinite};

/// A mutated plan: the tree, with placeholders for non-finite numbers.
pub struct Mutated {
    pub value: Value,
    /// (placeholder string, JSON token written in its place).
    nonfinite: Vec<(String, String)>,
}

impl Mutated {
    pub fn new(value: Value) -> Mutated {
        Mutated {
            value,
            nonfinite: Vec::new(),
        }
    }

    /// The plan file's text.
    pub fn text(&self) -> String {
        let mut s = serde_json::to_string_pretty(&self.value).expect("JSON");
        for (p, tok) in &self.nonfinite {
            s = s.replace(&format!("\"{p}\""), tok);
        }
        s
    }

    /// `x` as a value: a number, or a placeholder for a non-finite one.
    fn number(&mut self, x: f64, rng: &mut Rng) -> Value {
        match serde_json::Number::from_f64(x) {
            Some(n) => Value::Number(n),
            None => {
                let p = format!("@@nonfinite{}@@", self.nonfinite.len());
                self.nonfinite.push((p.clone(), json_nonfinite(x, rng)));
                Value::String(p)
            }
        }
    }
}

/// Every node's JSON pointer, in document order (the root is "").
fn pointers(v: &Value, at: String, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, c) in m {
                let esc = k.replace('~', "~0").replace('/', "~1");
                pointers(c, format!("{at}/{esc}"), out);
            }
        }
        Value::Array(a) => {
            for (i, c) in a.iter().enumerate() {
                pointers(c, format!("{at}/{i}"), out);
            }
        }
        _ => {}
    }
    out.push(at);
}

/// Short text of a value for messages.
fn short(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 60 {
        format!("{}...", &s[..s.floor_char_boundary(57)])
    } else {
        s
    }
}

/// The qpos address of every quaternion (ball joints, the work-piece's free joint) of the
/// model, for the quaternion scalings.
pub type QuatBlocks = [usize];

/// Apply one random mutation to `m`; returns what it did.
pub fn mutate(m: &mut Mutated, quats: &QuatBlocks, rng: &mut Rng) -> String {
    let mut all = Vec::new();
    pointers(&m.value, String::new(), &mut all);
    let of = |pred: &dyn Fn(&Value) -> bool| -> Vec<String> {
        all.iter()
            .filter(|p| !p.is_empty() && pred(m.value.pointer(p).expect("a node")))
            .cloned()
            .collect()
    };
    let numbers = of(&|v| v.is_number());
    let qpos: Vec<String> = numbers
        .iter()
        .filter(|p| p.contains("/qpos/"))
        .cloned()
        .collect();
    let kind = rng.below(100);
    if kind < 40 && !numbers.is_empty() {
        let p = if rng.chance(0.5) && !qpos.is_empty() {
            rng.pick(&qpos)
        } else {
            rng.pick(&numbers)
        }
        .clone();
        return perturb(m, &p, rng);
    }
    let steps = m.value["steps"].as_array().map_or(0, Vec::len);
    if kind < 50 && steps > 0 {
        return column(m, steps, rng);
    }
    if kind < 58 && steps > 0 && !quats.is_empty() {
        return scale_quaternion(m, steps, quats, rng);
    }
    let objects = of(&|v| v.as_object().is_some_and(|o| !o.is_empty()));
    let arrays = of(&|v| v.as_array().is_some_and(|a| !a.is_empty()));
    if kind < 68 && !objects.is_empty() {
        let p = rng.pick(&objects).clone();
        let o = m.value.pointer_mut(&p).unwrap().as_object_mut().unwrap();
        let key = o.keys().nth(rng.below(o.len())).unwrap().clone();
        o.remove(&key);
        return format!("{p}/{key} deleted");
    }
    if kind < 78 && !arrays.is_empty() {
        let p = rng.pick(&arrays).clone();
        let a = m.value.pointer_mut(&p).unwrap().as_array_mut().unwrap();
        let i = rng.below(a.len());
        let copy = a[i].clone();
        a.insert(i + 1, copy);
        return format!("{p}/{i} duplicated");
    }
    if kind < 89 {
        let p = rng.pick(&all[..all.len() - 1]).clone();
        return swap_type(m, &p, rng);
    }
    if !arrays.is_empty() {
        let p = rng.pick(&arrays).clone();
        let a = m.value.pointer_mut(&p).unwrap().as_array_mut().unwrap();
        let n = a.len();
        if rng.chance(0.5) {
            let k = rng.below(n);
            a.truncate(k);
            return format!("{p} cut from {n} to {k} elements");
        }
        let i = rng.below(n);
        a.remove(i);
        return format!("{p}/{i} removed (of {n})");
    }
    "nothing to mutate".into()
}

/// The number at `p` perturbed (integers often by integer steps).
fn perturb(m: &mut Mutated, p: &str, rng: &mut Rng) -> String {
    let old = m.value.pointer(p).unwrap().clone();
    let op = match old
        .as_i64()
        .map(i128::from)
        .or(old.as_u64().map(i128::from))
    {
        Some(v) => NumOp::random_int(rng, v),
        None => NumOp::random(rng),
    };
    let new = apply(m, &old, op, rng);
    let what = format!("{p}: {} -> {} ({op:?})", short(&old), short(&new));
    *m.value.pointer_mut(p).unwrap() = new;
    what
}

/// `op` applied to the number `old`.
fn apply(m: &mut Mutated, old: &Value, op: NumOp, rng: &mut Rng) -> Value {
    if let NumOp::Int(v) = op {
        return serde_json::from_str(&v.to_string()).expect("an integer");
    }
    let x = old.as_f64().unwrap_or(0.0);
    let y = op.apply(x);
    // Integers scaled up stay integers while they fit.
    if (old.is_i64() || old.is_u64()) && y.is_finite() && y.fract() == 0.0 && y.abs() < 9e18 {
        return Value::from(y as i64);
    }
    m.number(y, rng)
}

/// The same perturbation of qpos[i] at every step (a column).
fn column(m: &mut Mutated, steps: usize, rng: &mut Rng) -> String {
    let nq = m.value["steps"][0]["qpos"].as_array().map_or(0, Vec::len);
    if nq == 0 {
        return "nothing to mutate (no qpos)".into();
    }
    let i = rng.below(nq);
    let op = NumOp::random(rng);
    let mut seed = Rng::for_case(rng.next(), 0);
    for s in 0..steps {
        let p = format!("/steps/{s}/qpos/{i}");
        if let Some(old) = m.value.pointer(&p).cloned().filter(Value::is_number) {
            let new = apply(m, &old, op, &mut seed);
            *m.value.pointer_mut(&p).unwrap() = new;
        }
    }
    format!("/steps/*/qpos/{i}: every step {op:?}")
}

/// One ball quaternion (4 numbers at one of `quats`) times 10^k or 0, at one step or all.
fn scale_quaternion(m: &mut Mutated, steps: usize, quats: &QuatBlocks, rng: &mut Rng) -> String {
    let adr = *rng.pick(quats);
    let op = if rng.chance(0.15) {
        NumOp::Zero
    } else {
        NumOp::Scale(*rng.pick(&[155, 160, 200, 300, 2, -2, -155, -300]))
    };
    let (from, to, at) = if rng.chance(0.5) {
        let s = rng.below(steps);
        (s, s + 1, format!("step {s}"))
    } else {
        (0, steps, "every step".to_string())
    };
    for s in from..to {
        for k in adr..adr + 4 {
            let p = format!("/steps/{s}/qpos/{k}");
            if let Some(x) = m.value.pointer(&p).and_then(Value::as_f64) {
                let y = op.apply(x);
                // A zero component stays zero under a scale (not 10^k): the quaternion is
                // scaled as a whole.
                let y = if x == 0.0 && op != NumOp::Zero {
                    0.0
                } else {
                    y
                };
                let new = m.number(y, rng);
                *m.value.pointer_mut(&p).unwrap() = new;
            }
        }
    }
    format!(
        "/steps/{at}/qpos/{adr}..{}: quaternion {op:?} at {at}",
        adr + 4
    )
}

/// The value at `p` replaced by one of another type.
fn swap_type(m: &mut Mutated, p: &str, rng: &mut Rng) -> String {
    let old = m.value.pointer(p).unwrap().clone();
    let new = match &old {
        Value::Number(n) => {
            if rng.chance(0.5) {
                Value::String(n.to_string())
            } else {
                rng.pick(&[Value::Null, Value::Bool(true), serde_json::json!([n])])
                    .clone()
            }
        }
        Value::String(s) => {
            if let Ok(x) = s.parse::<f64>() {
                serde_json::json!(x)
            } else {
                rng.pick(&[serde_json::json!(1), serde_json::json!(-0.5), Value::Null])
                    .clone()
            }
        }
        Value::Array(_) | Value::Object(_) => rng
            .pick(&[
                serde_json::json!(1),
                serde_json::json!("x"),
                Value::Null,
                serde_json::json!([]),
                serde_json::json!({}),
            ])
            .clone(),
        Value::Bool(b) => serde_json::json!(if *b { 1 } else { 0 }),
        Value::Null => serde_json::json!(0),
    };
    let what = format!("{p}: {} -> {} (type swapped)", short(&old), short(&new));
    *m.value.pointer_mut(p).unwrap() = new;
    what
}
