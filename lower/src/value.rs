//! Compile-time values of the lowering.

use std::rc::Rc;

use ruff_python_ast as ast;
use stpr_ir::{Expr, Ty};

/// Python type of a scalar. Python floats and numpy float64 differ in what raises
/// (numpy returns inf/nan with a warning) and numpy comparisons give `numpy.bool_`,
/// which is not a real bool (a NotBool verdict when returned).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PyTy {
    Bool,
    Int,
    Float,
    NpFloat,
    NpBool,
}

impl PyTy {
    pub fn ir(self) -> Ty {
        match self {
            PyTy::Bool | PyTy::NpBool => Ty::Bool,
            PyTy::Int => Ty::I64,
            PyTy::Float | PyTy::NpFloat => Ty::F64,
        }
    }
    pub fn is_float(self) -> bool {
        matches!(self, PyTy::Float | PyTy::NpFloat)
    }
    pub fn name(self) -> &'static str {
        match self {
            PyTy::Bool => "bool",
            PyTy::Int => "int",
            PyTy::Float => "float",
            PyTy::NpFloat => "numpy.float64",
            PyTy::NpBool => "numpy.bool_",
        }
    }
}

/// A scalar: its IR expression is always a literal or a local (anything bigger is put
/// in a slot first), so it can be used any number of times.
#[derive(Clone, Debug, PartialEq)]
pub struct Scalar {
    pub ty: PyTy,
    pub e: Expr,
    /// Known not to be negative (>= 0 or NaN): `** fractional` cannot be complex.
    pub nonneg: bool,
    /// Bool expression: the Python value is really a complex number (from
    /// `negative ** fractional`); `e` is then meaningless (NaN). Uses that would not
    /// raise on a complex are refused at compile time.
    pub cplx: Option<Expr>,
}

impl Scalar {
    pub fn new(ty: PyTy, e: Expr) -> Scalar {
        let nonneg = match e {
            Expr::F(v) => v >= 0.0 || v.is_nan(),
            Expr::I(v) => v >= 0,
            _ => false,
        };
        Scalar {
            ty,
            e,
            nonneg,
            cplx: None,
        }
    }
    /// The number when it is a literal (a bool or an int as a float).
    pub fn const_f64(&self) -> Option<f64> {
        match self.e {
            Expr::F(v) => Some(v),
            Expr::I(v) => Some(v as f64),
            Expr::B(b) => Some(b as i64 as f64),
            _ => None,
        }
    }
    /// The int when it is a literal int or bool.
    pub fn const_i64(&self) -> Option<i64> {
        match (self.ty, &self.e) {
            (PyTy::Int, Expr::I(v)) => Some(*v),
            (PyTy::Bool, Expr::B(b)) => Some(*b as i64),
            _ => None,
        }
    }
}

/// A library module a name can denote: `math`, `numpy`, `numpy.linalg`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PyModule {
    Math,
    Numpy,
    Linalg,
}

/// The compile-time value of a name or an expression: what the lowering knows of the
/// Python object it denotes.
#[derive(Clone, Debug)]
pub enum Value<'a> {
    /// A number or a bool.
    Scalar(Scalar),
    /// A tuple.
    Tuple(Vec<Value<'a>>),
    /// A list: a tuple for every use of the subset, except where Python tells them
    /// apart (`+` of a list and a tuple, `==` between them). Never mutated: methods,
    /// item assignment and `+=` on it are refused.
    List(Vec<Value<'a>>),
    /// A numpy 1-D array built from a literal sequence of scalars.
    Array(Vec<Scalar>),
    None,
    Module(PyModule),
    /// A builtin or library function, by its qualified name (`abs`, `math.sqrt`, `np.clip`).
    Builtin(&'static str),
    /// A module-level `def`, inlined at each call.
    User(&'a ast::StmtFunctionDef),
    /// Library constant or function that exists but is outside the subset.
    Unsupported(String),
    /// A string constant: only compared with other constants at compile time.
    Str(String),
    /// A `lambda`, inlined at each call like a helper.
    Lambda(Rc<Lambda<'a>>),
    /// The value of an expression that always raised (a NameError...): the code that
    /// uses it never runs, so every operation on it gives Dead again.
    Dead,
}

impl Value<'_> {
    pub fn kind(&self) -> String {
        match self {
            Value::Scalar(s) => s.ty.name().to_owned(),
            Value::Tuple(_) => "tuple".into(),
            Value::List(_) => "list".into(),
            Value::Array(_) => "numpy array".into(),
            Value::None => "None".into(),
            Value::Module(_) => "module".into(),
            Value::Builtin(n) => format!("function {n}"),
            Value::User(d) => format!("function {}", d.name.id.as_str()),
            Value::Unsupported(n) => n.clone(),
            Value::Str(_) => "str".into(),
            Value::Lambda(_) => "function <lambda>".into(),
            Value::Dead => "value that is never computed".into(),
        }
    }
}

/// A lambda value: its defaults were evaluated where it was defined, as in Python; its
/// free names are read from the defining scope at call time (closure cells).
#[derive(Debug)]
pub struct Lambda<'a> {
    pub node: &'a ast::ExprLambda,
    /// One per parameter.
    pub defaults: Vec<Option<Value<'a>>>,
    /// The scope that defined it (0: module scope, where free names are globals).
    pub scope: u32,
}
