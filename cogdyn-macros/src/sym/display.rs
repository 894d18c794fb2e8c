//! Math-notation strings for doc comments: `−0.05·sin(θ1 + θ2) − 0.1·sin(θ1)`.
//!
//! Display names of the variables, `·` for products, superscripts for integer powers, `a/b` for
//! quotients, `−` (U+2212) for minus, the fewest parentheses that keep the meaning, and the
//! same term order as the emitted code (positive terms, then subtracted ones, then the
//! constant). Constants are written as the user would write them, without the noise of
//! folding: `0.00077`, not `0.0007700000000000001` (at most 12 significant digits, see
//! [`decimal`]); the emitted code keeps their exact values. Shared subexpressions are written out at every use, so a string can be much
//! larger than its DAG: use [`Graph::display_bounded`] where that matters.
//!
//! The rendering recurses, so it stops at [`MAX_DEPTH`] nested operations (far beyond any
//! formula worth reading) instead of overflowing the stack: `display` then gives `…` and
//! `display_bounded` gives `None`.

use super::expr::{Graph, Node, NodeId, val};

/// Nesting depth at which a string is given up.
pub(super) const MAX_DEPTH: usize = 256;

/// Binding strength, weakest first (as in `emit`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
enum Prec {
    Add,
    Mul,
    Unary,
    Atom,
}

struct Text {
    s: String,
    prec: Prec,
}

impl Text {
    fn at(self, min: Prec) -> String {
        if self.prec < min {
            format!("({})", self.s)
        } else {
            self.s
        }
    }
}

/// A constant as the user would write it: `−` for a negative one, then [`decimal`] of its
/// magnitude.
fn number(x: f64) -> String {
    if x < 0.0 {
        format!("−{}", decimal(-x))
    } else {
        decimal(x)
    }
}

/// Significant digits of the exact value of an `f64` that [`decimal`] works from (enough that
/// its relative-error test is decided by the value, not by the rounding of the test).
const EXACT_DIGITS: u32 = 30;

/// Most significant digits [`decimal`] shortens a constant to.
const MAX_DIGITS: u32 = 12;

/// The shortest decimal of `x ≥ 0` with at most [`MAX_DIGITS`] significant digits whose
/// relative error is at most 10⁻¹²: folding noise is dropped (`1.54e-2·0.05` is
/// `0.0007700000000000001` as an `f64`, shown `0.00077`; `0.1 + 0.2` is `0.3`; `1/3` is
/// `0.333333333333`), while a constant the user wrote with up to 12 digits is shown with all
/// of them. If no such decimal exists, the shortest one that reads back as `x` (Rust's `{}`).
///
/// Laid out without an exponent for 10⁻⁶ ≤ `x` < 10¹⁶ (`0.0000129`, `2`, `9.81`; an integer has
/// no `.0`), else as Rust writes it, `1e-20`, `6.02e23`. The emitted code keeps the exact value
/// (`emit` writes the shortest round-trip literal).
fn decimal(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        // Not reached for non-finite constants (the graph has none), but harmless.
        return format!("{}", x.abs());
    }
    // `x = digits · 10^(exp − EXACT_DIGITS + 1)`, `digits` the first `EXACT_DIGITS` significant
    // digits of its exact binary value (correctly rounded by the formatter).
    let Some((digits, exp)) = split_exponential(&format!("{:.*e}", EXACT_DIGITS as usize - 1, x))
    else {
        return format!("{x}");
    };
    let Ok(full) = digits.parse::<u128>() else {
        return format!("{x}");
    };
    for p in 1..=MAX_DIGITS {
        let unit = 10u128.pow(EXACT_DIGITS - p);
        let rounded = (full + unit / 2) / unit;
        let err = full.abs_diff(rounded * unit);
        // err / full ≤ 10⁻¹², exactly (an overflow means a far larger error).
        if err.checked_mul(10u128.pow(12)).is_some_and(|e| e <= full) {
            // Rounding up may carry into a new digit (9.99… → 10).
            let (ds, exp) = if rounded == 10u128.pow(p) {
                ("1".to_owned(), exp + 1)
            } else {
                (rounded.to_string(), exp)
            };
            return layout(&ds, exp);
        }
    }
    match split_exponential(&format!("{x:e}")) {
        Some((ds, exp)) => layout(&ds, exp),
        None => format!("{x}"),
    }
}

/// The digits (without the point) and the exponent of `d.ddde±n`.
fn split_exponential(s: &str) -> Option<(String, i32)> {
    let (m, e) = s.split_once('e')?;
    Some((m.replace('.', ""), e.parse().ok()?))
}

/// `d₀.d₁d₂… · 10^exp` from its significant digits `ds` (trailing zeros dropped).
fn layout(ds: &str, exp: i32) -> String {
    let ds = ds.trim_end_matches('0');
    let ds = if ds.is_empty() { "0" } else { ds };
    let n = ds.len() as i32;
    match exp {
        0..=15 if n <= exp + 1 => format!("{ds}{}", "0".repeat((exp + 1 - n) as usize)),
        0..=15 => {
            let (int, frac) = ds.split_at(exp as usize + 1);
            format!("{int}.{frac}")
        }
        -6..=-1 => format!("0.{}{ds}", "0".repeat((-exp - 1) as usize)),
        _ => match ds.split_at(1) {
            (d, "") => format!("{d}e{exp}"),
            (d, rest) => format!("{d}.{rest}e{exp}"),
        },
    }
}

fn superscript(n: u32) -> String {
    const DIGITS: [char; 10] = ['⁰', '¹', '²', '³', '⁴', '⁵', '⁶', '⁷', '⁸', '⁹'];
    // `to_digit(10)` of a decimal digit is below 10, so the index is in bounds.
    n.to_string()
        .chars()
        .filter_map(|c| c.to_digit(10))
        .map(|d| DIGITS[d as usize])
        .collect()
}

impl Graph {
    /// Math-notation string of `e`, e.g. `−0.05·sin(θ1 + θ2) − 0.1·sin(θ1)`; `…` for an
    /// expression nested deeper than [`MAX_DEPTH`].
    pub fn display(&self, e: NodeId) -> String {
        self.text(e, usize::MAX, 0)
            .map_or_else(|| "…".to_owned(), |t| t.s)
    }

    /// Like [`Graph::display`], or `None` if the string would be longer than `max_len` bytes
    /// (stops early, so it is cheap on huge expressions) or nested deeper than [`MAX_DEPTH`].
    pub fn display_bounded(&self, e: NodeId, max_len: usize) -> Option<String> {
        self.text(e, max_len, 0).map(|t| t.s)
    }

    /// `None` if longer than `max` or deeper than `MAX_DEPTH` (`depth` is that of `id`).
    fn text(&self, id: NodeId, max: usize, depth: usize) -> Option<Text> {
        if depth > MAX_DEPTH {
            return None;
        }
        let d = depth + 1;
        let t = match self.node(id) {
            Node::Hold(a) => return self.text(*a, max, depth),
            Node::Const(c) => {
                let c = val(*c);
                Text {
                    s: number(c),
                    prec: if c < 0.0 { Prec::Unary } else { Prec::Atom },
                }
            }
            Node::Var(i) => Text {
                s: self.vars[*i as usize].display.clone(), // `vars[i]` exists: see `Graph::vars`
                prec: Prec::Atom,
            },
            Node::Add(c, ts) => {
                let mut pos = Vec::new();
                let mut neg = Vec::new();
                for &t in ts.iter() {
                    match self.node(t) {
                        Node::Mul(k, fs) if val(*k) < 0.0 => {
                            neg.push(self.product_text(-val(*k), fs, max, d)?.at(Prec::Mul))
                        }
                        _ => pos.push(self.text(t, max, d)?.at(Prec::Mul)),
                    }
                }
                let c = val(*c);
                if c > 0.0 {
                    pos.push(number(c));
                } else if c < 0.0 {
                    neg.push(number(-c));
                }
                let mut s = String::new();
                for (i, (minus, t)) in pos
                    .iter()
                    .map(|t| (false, t))
                    .chain(neg.iter().map(|t| (true, t)))
                    .enumerate()
                {
                    s.push_str(match (i, minus) {
                        (0, false) => "",
                        (0, true) => "−",
                        (_, false) => " + ",
                        (_, true) => " − ",
                    });
                    s.push_str(t);
                }
                Text { s, prec: Prec::Add }
            }
            Node::Mul(k, fs) => self.product_text(val(*k), fs, max, depth)?,
            Node::Powi(b, n) => {
                let base = self.text(*b, max, d)?.at(Prec::Atom);
                let p = format!("{base}{}", superscript(n.unsigned_abs()));
                if *n > 0 {
                    Text {
                        s: p,
                        prec: Prec::Atom,
                    }
                } else {
                    Text {
                        s: format!("1/{p}"),
                        prec: Prec::Mul,
                    }
                }
            }
            Node::Sin(a) => Text {
                s: format!("sin({})", self.text(*a, max, d)?.s),
                prec: Prec::Atom,
            },
            Node::Cos(a) => Text {
                s: format!("cos({})", self.text(*a, max, d)?.s),
                prec: Prec::Atom,
            },
            Node::Sqrt(a) => Text {
                s: format!("√({})", self.text(*a, max, d)?.s),
                prec: Prec::Atom,
            },
            Node::Atan2([y, x]) => Text {
                s: format!(
                    "atan2({}, {})",
                    self.text(*y, max, d)?.s,
                    self.text(*x, max, d)?.s
                ),
                prec: Prec::Atom,
            },
        };
        (t.s.len() <= max).then_some(t)
    }

    /// `k·f1·f2/(g1·g2)` for `k · Π fs` (the factors with negative powers go below the line).
    fn product_text(&self, k: f64, fs: &[NodeId], max: usize, depth: usize) -> Option<Text> {
        let d = depth + 1;
        let mut num = Vec::new();
        let mut den = Vec::new();
        if k.abs() != 1.0 {
            num.push(Text {
                s: number(k.abs()),
                prec: Prec::Atom,
            });
        }
        for &f in fs {
            match self.node(f) {
                Node::Powi(b, n) if *n < 0 => {
                    let base = self.text(*b, max, d)?;
                    den.push(match n {
                        -1 => base,
                        _ => Text {
                            s: format!("{}{}", base.at(Prec::Atom), superscript(n.unsigned_abs())),
                            prec: Prec::Atom,
                        },
                    });
                }
                _ => num.push(self.text(f, max, d)?),
            }
        }
        let mut prec = match (&num[..], den.is_empty()) {
            ([only], true) => only.prec,
            _ => Prec::Mul,
        };
        let mut s = if num.is_empty() {
            "1".to_owned()
        } else {
            num.into_iter()
                .map(|t| t.at(Prec::Mul))
                .collect::<Vec<_>>()
                .join("·")
        };
        if !den.is_empty() {
            let d = match <[Text; 1]>::try_from(den) {
                Ok([only]) => only.at(Prec::Atom),
                Err(den) => format!(
                    "({})",
                    den.into_iter()
                        .map(|t| t.at(Prec::Mul))
                        .collect::<Vec<_>>()
                        .join("·")
                ),
            };
            s = format!("{s}/{d}");
        }
        if k < 0.0 {
            s = format!("−{s}");
            prec = if prec == Prec::Atom {
                Prec::Unary
            } else {
                Prec::Mul
            };
        }
        Some(Text { s, prec })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_link_strings() {
        let mut g = Graph::new();
        let th1 = g.var("th1", "θ1", Some("1"));
        let th2 = g.var("th2", "θ2", Some("2"));
        let dth1 = g.var("dth1", "θ̇1", Some("1"));
        let dth2 = g.var("dth2", "θ̇2", Some("2"));
        let l1 = g.var("l1", "l1", None);
        let lg2 = g.var("lg2", "l_G2", None);
        let a = g.add(th1, th2);
        let s12 = g.sin(a);
        let s1 = g.sin(th1);
        let t1 = g.scale(-0.05, s12);
        let t2 = g.scale(0.1, s1);
        let e = g.sub(t1, t2);
        assert_eq!(g.display(e), "−0.05·sin(θ1 + θ2) − 0.1·sin(θ1)");
        let ls = g.mul(l1, s1);
        let e = g.neg(ls);
        assert_eq!(g.display(e), "−l1·sin(θ1)");
        // K12 = ∂/∂t of −l_G2·sin(θ1 + θ2), i.e. −l_G2·(θ̇1 + θ̇2)·cos(θ1 + θ2).
        let x = g.mul(lg2, s12);
        let x = g.neg(x);
        let k12 = g.time_derivative(x, &[(th1, dth1), (th2, dth2)]);
        // Forward-mode time derivative: the paper's eq. (33) form, with its dot restored.
        assert_eq!(g.display(k12), "−l_G2·(θ̇1 + θ̇2)·cos(θ1 + θ2)");
    }

    #[test]
    fn constants_are_shown_as_written() {
        let cases: [(f64, &str); 22] = [
            (1.54e-2 * 0.05, "0.00077"),
            (0.0007700000000000001, "0.00077"),
            (0.1 + 0.2, "0.3"),
            (1.0 / 3.0, "0.333333333333"),
            (2.0 / 3.0, "0.666666666667"),
            (1.0 / 7.0, "0.142857142857"),
            (std::f64::consts::PI, "3.14159265359"),
            (1e-20, "1e-20"),
            (6.02e23, "6.02e23"),
            (1.602176634e-19, "1.602176634e-19"),
            (-0.05, "−0.05"),
            (-(0.1 + 0.2), "−0.3"),
            (-1e-20, "−1e-20"),
            (2.0, "2"),
            (100.0, "100"),
            (9.81, "9.81"),
            (0.0000129, "0.0000129"),
            (3.850000000000001e-5, "0.0000385"),
            (0.999999999999999, "1"),
            (123456789012.0, "123456789012"),
            // More than 12 digits the user wrote, not noise: kept as they read back.
            (1.0000000000123, "1.0000000000123"),
            (1234567890123.0, "1234567890123"),
        ];
        for (x, want) in cases {
            assert_eq!(number(x), want, "{x:?}");
        }
        let more: [(f64, &str); 6] = [
            (0.0, "0"),
            (1e16, "1e16"),
            (1e15, "1000000000000000"),
            (1e-6, "0.000001"),
            (9.999999e-7, "9.999999e-7"),
            // 12 digits would be off by 1.3·10⁻¹²: the shortest round-trip form.
            (f64::MAX, "1.7976931348623157e308"),
        ];
        for (x, want) in more {
            assert_eq!(number(x), want, "{x:?}");
        }
        // In formulas: coefficients, constant terms and lone constants.
        let mut g = Graph::new();
        let x = g.var("x", "x", None);
        let k = g.constant(1.54e-2);
        let k = g.scale(0.05, k);
        let e = g.mul(k, x);
        let c = g.constant(-(0.1 + 0.2));
        let e = g.add(e, c);
        assert_eq!(g.display(e), "0.00077·x − 0.3");
        assert_eq!(g.display(k), "0.00077");
        let n = g.neg(k);
        assert_eq!(g.display(n), "−0.00077");
    }

    #[test]
    fn operators_and_parentheses() {
        let mut g = Graph::new();
        let x = g.var("x", "x", None);
        let y = g.var("y", "y", None);
        let xy = g.add(x, y);
        let x2 = g.powi(x, 2);
        let one = g.one;
        let den = g.add(one, x2);
        let q = g.div(y, den);
        assert_eq!(g.display(q), "y/(x² + 1)");
        let sq = g.powi(xy, 2);
        assert_eq!(g.display(sq), "(x + y)²");
        let d = g.sub(x, y);
        let m = g.mul(d, y);
        assert_eq!(g.display(m), "y·(x − y)");
        let r = g.sqrt(den);
        let a = g.atan2(y, r);
        assert_eq!(g.display(a), "atan2(y, √(x² + 1))");
        let inv = g.powi(xy, -3);
        assert_eq!(g.display(inv), "1/(x + y)³");
        let p = g.mul(x, y);
        let q = g.div(g.one, p);
        assert_eq!(g.display(q), "1/(x·y)");
        let n = g.neg(d);
        assert_eq!(g.display(n), "y − x");
        let k = g.constant(-1.5);
        let e = g.add(x, k);
        assert_eq!(g.display(e), "x − 1.5");
        assert_eq!(g.display_bounded(e, 3), None);
        assert_eq!(g.display_bounded(e, 20).as_deref(), Some("x − 1.5"));
    }
}
