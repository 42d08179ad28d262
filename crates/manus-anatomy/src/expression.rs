//! Arithmetic expressions in a joint's angle `q` [rad] and velocity `qdot` [rad/s]: the passive
//! moments of OpenSim's `ExpressionBasedCoordinateForce`, whose expressions are written in
//! OpenSim's Lepton syntax.
//!
//! The subset read: numbers (`1`, `0.5`, `2e-3`), `q` and `qdot`, `+ - * / ^` with the usual
//! precedence (`^` binds tightest and groups to the right; unary minus binds looser than `^`, so
//! `-q^2` is `-(q^2)`), parentheses, and the functions `exp log sqrt sin cos tan tanh abs
//! square cube step` (of one argument; `step(x)` is 1 for x >= 0, else 0) and `min max` (of
//! two). Evaluation gives the value and its derivative in `q` (forward-mode differentiation:
//! exact, no step size).

use std::fmt;

/// A parsed expression.
#[derive(Debug, Clone, PartialEq)]
pub struct Expression {
    root: Node,
}

#[derive(Debug, Clone, PartialEq)]
enum Node {
    Number(f64),
    Q,
    Qdot,
    Neg(Box<Node>),
    Binary(char, Box<Node>, Box<Node>),
    Call(Function, Vec<Node>),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Function {
    Exp,
    Log,
    Sqrt,
    Sin,
    Cos,
    Tan,
    Tanh,
    Abs,
    Square,
    Cube,
    Step,
    Min,
    Max,
}

impl Function {
    fn named(name: &str) -> Option<(Function, usize)> {
        Some(match name {
            "exp" => (Function::Exp, 1),
            "log" => (Function::Log, 1),
            "sqrt" => (Function::Sqrt, 1),
            "sin" => (Function::Sin, 1),
            "cos" => (Function::Cos, 1),
            "tan" => (Function::Tan, 1),
            "tanh" => (Function::Tanh, 1),
            "abs" => (Function::Abs, 1),
            "square" => (Function::Square, 1),
            "cube" => (Function::Cube, 1),
            "step" => (Function::Step, 1),
            "min" => (Function::Min, 2),
            "max" => (Function::Max, 2),
            _ => return None,
        })
    }
}

/// Why a text is not an expression of the subset, with the character position.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("at character {at}: {message}")]
pub struct ExpressionError {
    pub at: usize,
    pub message: String,
}

impl Expression {
    /// Parses `text`.
    pub fn parse(text: &str) -> Result<Expression, ExpressionError> {
        Expression::parse_with(text, None)
    }

    /// Parses `text` as a function of the one variable `variable` (OpenSim's
    /// `ExpressionBasedFunction`), read as `q`; `qdot` is then no variable.
    pub fn parse_function_of(text: &str, variable: &str) -> Result<Expression, ExpressionError> {
        Expression::parse_with(text, Some(variable))
    }

    fn parse_with(text: &str, variable: Option<&str>) -> Result<Expression, ExpressionError> {
        let mut p = Parser {
            chars: text.chars().collect(),
            at: 0,
            variable: variable.map(str::to_string),
        };
        let root = p.sum()?;
        p.skip_space();
        if p.at < p.chars.len() {
            return Err(p.error(format!("unexpected `{}`", p.chars[p.at])));
        }
        Ok(Expression { root })
    }

    /// The value at (`q`, `qdot`) and its derivative in `q`.
    pub fn eval(&self, q: f64, qdot: f64) -> (f64, f64) {
        eval(&self.root, q, qdot)
    }

    /// Whether the expression uses `qdot`.
    pub fn uses_qdot(&self) -> bool {
        fn uses(n: &Node) -> bool {
            match n {
                Node::Qdot => true,
                Node::Number(_) | Node::Q => false,
                Node::Neg(a) => uses(a),
                Node::Binary(_, a, b) => uses(a) || uses(b),
                Node::Call(_, args) => args.iter().any(uses),
            }
        }
        uses(&self.root)
    }
}

impl Expression {
    /// The expression as Lepton text with `q` written as `q_text` (in parentheses unless it is
    /// `q`): the same function of another argument.
    pub fn text_in(&self, q_text: &str) -> String {
        let q = if q_text == "q" {
            q_text.to_string()
        } else {
            format!("({q_text})")
        };
        Written(self, &q).to_string()
    }
}

impl fmt::Display for Expression {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", Written(self, "q"))
    }
}

/// An expression with its `q` written as the given text.
struct Written<'a>(&'a Expression, &'a str);

impl fmt::Display for Written<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let q = self.1;
        fn write(n: &Node, q: &str, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            match n {
                Node::Number(v) => write!(f, "({v})"),
                Node::Q => f.write_str(q),
                Node::Qdot => f.write_str("qdot"),
                Node::Neg(a) => {
                    f.write_str("(-")?;
                    write(a, q, f)?;
                    f.write_str(")")
                }
                Node::Binary(op, a, b) => {
                    f.write_str("(")?;
                    write(a, q, f)?;
                    write!(f, "{op}")?;
                    write(b, q, f)?;
                    f.write_str(")")
                }
                Node::Call(func, args) => {
                    write!(f, "{}(", format!("{func:?}").to_lowercase())?;
                    for (k, a) in args.iter().enumerate() {
                        if k > 0 {
                            f.write_str(",")?;
                        }
                        write(a, q, f)?;
                    }
                    f.write_str(")")
                }
            }
        }
        write(&self.0.root, q, f)
    }
}

fn eval(n: &Node, q: f64, qdot: f64) -> (f64, f64) {
    match n {
        Node::Number(v) => (*v, 0.0),
        Node::Q => (q, 1.0),
        Node::Qdot => (qdot, 0.0),
        Node::Neg(a) => {
            let (v, d) = eval(a, q, qdot);
            (-v, -d)
        }
        Node::Binary(op, a, b) => {
            let ((u, du), (v, dv)) = (eval(a, q, qdot), eval(b, q, qdot));
            match op {
                '+' => (u + v, du + dv),
                '-' => (u - v, du - dv),
                '*' => (u * v, du * v + u * dv),
                '/' => (u / v, (du * v - u * dv) / (v * v)),
                _ => {
                    // u^v: d = v u^(v-1) du + u^v ln(u) dv (the second term only where v moves).
                    let p = u.powf(v);
                    let d = if du == 0.0 {
                        0.0
                    } else {
                        v * u.powf(v - 1.0) * du
                    };
                    let e = if dv == 0.0 { 0.0 } else { p * u.ln() * dv };
                    (p, d + e)
                }
            }
        }
        Node::Call(func, args) => {
            let (x, dx) = eval(&args[0], q, qdot);
            let (v, slope) = match func {
                Function::Exp => (x.exp(), x.exp()),
                Function::Log => (x.ln(), 1.0 / x),
                Function::Sqrt => (x.sqrt(), 0.5 / x.sqrt()),
                Function::Sin => (x.sin(), x.cos()),
                Function::Cos => (x.cos(), -x.sin()),
                Function::Tan => (x.tan(), 1.0 / (x.cos() * x.cos())),
                Function::Tanh => (x.tanh(), 1.0 - x.tanh() * x.tanh()),
                Function::Abs => (x.abs(), if x < 0.0 { -1.0 } else { 1.0 }),
                Function::Square => (x * x, 2.0 * x),
                Function::Cube => (x * x * x, 3.0 * x * x),
                Function::Step => (if x >= 0.0 { 1.0 } else { 0.0 }, 0.0),
                Function::Min | Function::Max => {
                    let (y, dy) = eval(&args[1], q, qdot);
                    let first = if *func == Function::Min {
                        x <= y
                    } else {
                        x >= y
                    };
                    return if first { (x, dx) } else { (y, dy) };
                }
            };
            (v, slope * dx)
        }
    }
}

struct Parser {
    chars: Vec<char>,
    at: usize,
    /// A function's own variable, read as `q` (then `q` and `qdot` are not variables).
    variable: Option<String>,
}

impl Parser {
    fn error(&self, message: String) -> ExpressionError {
        ExpressionError {
            at: self.at,
            message,
        }
    }

    fn skip_space(&mut self) {
        while self.at < self.chars.len() && self.chars[self.at].is_whitespace() {
            self.at += 1;
        }
    }

    fn peek(&mut self) -> Option<char> {
        self.skip_space();
        self.chars.get(self.at).copied()
    }

    fn eat(&mut self, c: char) -> bool {
        if self.peek() == Some(c) {
            self.at += 1;
            true
        } else {
            false
        }
    }

    /// sum := product (('+' | '-') product)*
    fn sum(&mut self) -> Result<Node, ExpressionError> {
        let mut left = self.product()?;
        while let Some(op @ ('+' | '-')) = self.peek() {
            self.at += 1;
            left = Node::Binary(op, Box::new(left), Box::new(self.product()?));
        }
        Ok(left)
    }

    /// product := unary (('*' | '/') unary)*
    fn product(&mut self) -> Result<Node, ExpressionError> {
        let mut left = self.unary()?;
        while let Some(op @ ('*' | '/')) = self.peek() {
            self.at += 1;
            left = Node::Binary(op, Box::new(left), Box::new(self.unary()?));
        }
        Ok(left)
    }

    /// unary := '-' unary | '+' unary | power
    fn unary(&mut self) -> Result<Node, ExpressionError> {
        if self.eat('-') {
            return Ok(Node::Neg(Box::new(self.unary()?)));
        }
        if self.eat('+') {
            return self.unary();
        }
        self.power()
    }

    /// power := atom ('^' unary)?   (right-associative: 2^3^2 = 2^9)
    fn power(&mut self) -> Result<Node, ExpressionError> {
        let base = self.atom()?;
        if self.eat('^') {
            return Ok(Node::Binary('^', Box::new(base), Box::new(self.unary()?)));
        }
        Ok(base)
    }

    fn atom(&mut self) -> Result<Node, ExpressionError> {
        match self.peek() {
            None => Err(self.error("the expression ends too early".into())),
            Some('(') => {
                self.at += 1;
                let inner = self.sum()?;
                if !self.eat(')') {
                    return Err(self.error("a `(` is not closed".into()));
                }
                Ok(inner)
            }
            Some(c) if c.is_ascii_digit() || c == '.' => self.number(),
            Some(c) if c.is_alphabetic() || c == '_' => {
                let start = self.at;
                while self.at < self.chars.len()
                    && (self.chars[self.at].is_alphanumeric() || self.chars[self.at] == '_')
                {
                    self.at += 1;
                }
                let name: String = self.chars[start..self.at].iter().collect();
                if self.peek() == Some('(') {
                    let Some((func, arity)) = Function::named(&name) else {
                        self.at = start;
                        return Err(self.error(format!("unknown function `{name}`")));
                    };
                    self.at += 1;
                    let mut args = vec![self.sum()?];
                    while self.eat(',') {
                        args.push(self.sum()?);
                    }
                    if !self.eat(')') {
                        return Err(self.error(format!("`{name}(` is not closed")));
                    }
                    if args.len() != arity {
                        self.at = start;
                        return Err(self.error(format!(
                            "`{name}` takes {arity} argument(s), not {}",
                            args.len()
                        )));
                    }
                    return Ok(Node::Call(func, args));
                }
                match (&self.variable, name.as_str()) {
                    (Some(v), _) if *v == name => Ok(Node::Q),
                    (None, "q") => Ok(Node::Q),
                    (None, "qdot") => Ok(Node::Qdot),
                    (Some(v), _) => {
                        self.at = start;
                        Err(self.error(format!(
                            "unknown variable `{name}` (the function's variable is {v})"
                        )))
                    }
                    (None, _) => {
                        self.at = start;
                        Err(self.error(format!(
                            "unknown variable `{name}` (the variables are q and qdot)"
                        )))
                    }
                }
            }
            Some(c) => Err(self.error(format!("unexpected `{c}`"))),
        }
    }

    fn number(&mut self) -> Result<Node, ExpressionError> {
        let start = self.at;
        let digits = |p: &mut Parser| {
            while p.at < p.chars.len() && (p.chars[p.at].is_ascii_digit() || p.chars[p.at] == '.') {
                p.at += 1;
            }
        };
        digits(self);
        if self.at < self.chars.len() && matches!(self.chars[self.at], 'e' | 'E') {
            let mark = self.at;
            self.at += 1;
            if self.at < self.chars.len() && matches!(self.chars[self.at], '+' | '-') {
                self.at += 1;
            }
            if self.at < self.chars.len() && self.chars[self.at].is_ascii_digit() {
                digits(self);
            } else {
                self.at = mark;
            }
        }
        let text: String = self.chars[start..self.at].iter().collect();
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(Node::Number(v)),
            _ => {
                self.at = start;
                Err(self.error(format!("`{text}` is not a finite number")))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn value(text: &str, q: f64, qdot: f64) -> f64 {
        Expression::parse(text).unwrap().eval(q, qdot).0
    }

    #[test]
    fn precedence_and_associativity_are_leptons() {
        assert_eq!(value("1+2*3", 0.0, 0.0), 7.0);
        assert_eq!(value("(1+2)*3", 0.0, 0.0), 9.0);
        assert_eq!(value("2^3^2", 0.0, 0.0), 512.0);
        assert_eq!(value("-q^2", 3.0, 0.0), -9.0);
        assert_eq!(value("8/4/2", 0.0, 0.0), 1.0);
        assert_eq!(value("1-2-3", 0.0, 0.0), -4.0);
        assert_eq!(value("2e-3*q - 1.5E2*qdot", 1000.0, 0.01), 0.5);
        assert_eq!(value("min(q,1)+max(q,-1)+step(q-2)", 3.0, 0.0), 5.0);
        assert_eq!(value("square(q)+cube(2)+abs(-1)", 3.0, 0.0), 18.0);
    }

    #[test]
    fn the_slope_is_the_derivative_in_q() {
        // Central differences (h = 1e-6: error ~1e-10) at seeded points away from kinks.
        let texts = [
            "(0.3)*(exp(-(2.1)*(q-(0.2)))-1)-(0.05)*(exp((4)*(q-(1.1)))-1)-(0.01)*qdot",
            "0+(0.1)*(min(max(q,-0.2),1))^0+(-0.2)*(min(max(q,-0.2),1))^1+(0.4)*(min(max(q,-0.2),1))^3",
            "sin(q)*cos(2*q)/(1+square(q))+tanh(q)-sqrt(q+2)+log(q+3)+q^q",
        ];
        let mut seed = 3u64;
        for text in texts {
            let e = Expression::parse(text).unwrap();
            for _ in 0..100 {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                let q = 0.05 + 0.9 * ((seed >> 11) as f64 / (1u64 << 53) as f64);
                let h = 1e-6;
                let fd = (e.eval(q + h, 0.3).0 - e.eval(q - h, 0.3).0) / (2.0 * h);
                let (_, d) = e.eval(q, 0.3);
                assert!(
                    (d - fd).abs() < 1e-7 * (1.0 + d.abs()),
                    "{text} at {q}: {d} vs {fd}"
                );
            }
        }
    }

    #[test]
    fn what_it_prints_parses_back_to_the_same_values() {
        let e =
            Expression::parse("-(0.1)*max(q-(0.3),0)-2*min(q,0)^2+exp(-q)/3-(0.02)*qdot").unwrap();
        let again = Expression::parse(&e.to_string()).unwrap();
        for q in [-1.0, -0.2, 0.0, 0.4, 1.3] {
            assert_eq!(e.eval(q, 0.7), again.eval(q, 0.7));
        }
        assert!(e.uses_qdot());
        assert!(!Expression::parse("q^2").unwrap().uses_qdot());
    }

    #[test]
    fn bad_text_is_an_error_with_its_position() {
        for (text, says) in [
            ("q+", "ends too early"),
            ("(q", "not closed"),
            ("foo(q)", "unknown function `foo`"),
            ("theta*2", "unknown variable `theta`"),
            ("min(q)", "takes 2 argument(s)"),
            ("q $ 2", "unexpected `$`"),
            ("1e999*q", "not a finite number"),
            ("q 2", "unexpected `2`"),
        ] {
            let err = Expression::parse(text).unwrap_err();
            assert!(err.to_string().contains(says), "{text}: {err}");
        }
    }

    #[test]
    fn a_function_of_its_own_variable_and_the_same_function_of_another_argument() {
        // OpenSim's ExpressionBasedFunction names its variable; read as q.
        let f = Expression::parse_function_of("2*x^2-exp(-x)+max(x,0.5)", "x").unwrap();
        let g = Expression::parse("2*q^2-exp(-q)+max(q,0.5)").unwrap();
        for x in [-1.0, 0.2, 0.7, 3.0] {
            assert_eq!(f.eval(x, 0.0), g.eval(x, 0.0));
        }
        // q and qdot are not the function's variables.
        for text in ["x+q", "x*qdot"] {
            let err = Expression::parse_function_of(text, "x").unwrap_err();
            assert!(
                err.to_string().contains("the function's variable is x"),
                "{err}"
            );
        }
        // Written in another argument: f(3 q - 1), by its value and its slope (chain rule).
        let h = Expression::parse(&g.text_in("3*q-1")).unwrap();
        for q in [-0.4, 0.1, 0.45, 1.2] {
            let (v, d) = h.eval(q, 0.0);
            let (gv, gd) = g.eval(3.0 * q - 1.0, 0.0);
            assert!((v - gv).abs() < 1e-12 * gv.abs().max(1.0), "{q}");
            assert!((d - 3.0 * gd).abs() < 1e-12 * gd.abs().max(1.0), "{q}");
        }
        // Written in q, it is its own text.
        assert_eq!(g.text_in("q"), g.to_string());
    }
}
