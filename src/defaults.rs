//! Every default value in one place: the CLI's flags and the library's configuration
//! types both read them, so `--help` and `Default` cannot drift apart.

/// Points kept per constraint region (the paper's K).
pub const K: usize = 1000;
/// Seed of the samplers and of RRT*.
pub const SEED: u64 = 0;
/// RRT*'s iteration budget.
pub const RRT_ITERATIONS: usize = 20_000;
/// Certificate-and-replan rounds before a path that still fails is `uncertified`.
pub const MAX_REFINEMENTS: u32 = 8;
/// Certified planning: cells are not split below this side (metres).
pub const MIN_CELL: f64 = 0.01;
/// Certified planning: the quadtree stops (undecided) at this many cells.
pub const MAX_CELLS: usize = 200_000;
/// Certified planning: seconds before it stops (undecided).
pub const CERTIFIED_TIME_S: f64 = 30.0;
/// Rejection sampling may try this many points per point kept.
pub const TRIES_PER_POINT: usize = 200;

/// Runs per configuration in `stpr eval` (seeds 0..N).
pub const EVAL_RUNS: u64 = 10;
/// The K values of `stpr eval`; the first is the one of Tables 1 and 3.
pub const EVAL_K: [usize; 3] = [1000, 100, 10_000];
/// Where `stpr eval` writes its tables and plots.
pub const EVAL_OUT: &str = "eval-out";

/// Random points of `stpr audit`.
pub const AUDIT_POINTS: usize = 1000;
/// Random cases of `stpr fuzz` (the edge points come on top).
pub const FUZZ_CASES: usize = 2000;
/// Traps one fuzz batch survives: fuzzing wants every finding.
pub const FUZZ_MAX_TRAPS: u32 = 256;

/// The LLM endpoint (vLLM's default port).
pub const LLM_BASE_URL: &str = "http://127.0.0.1:8000/v1";
/// The model asked for (the paper's best).
pub const LLM_MODEL: &str = "llama-3.1-70b-instruct";
/// The environment variable that holds the API key.
pub const LLM_API_KEY_ENV: &str = "OPENAI_API_KEY";
/// The paper's sampling parameters.
pub const LLM_TEMPERATURE: f64 = 0.2;
/// The paper's sampling parameters.
pub const LLM_TOP_P: f64 = 0.7;
/// Tokens one reply may use.
pub const LLM_MAX_TOKENS: u32 = 1024;
/// Seconds to connect to the LLM server.
pub const LLM_CONNECT_TIMEOUT_S: f64 = 10.0;
/// Seconds to wait for a reply.
pub const LLM_READ_TIMEOUT_S: f64 = 120.0;
/// Retries on 429 and 5xx.
pub const LLM_RETRIES: u32 = 3;
/// Repair turns after a reply fails validation.
pub const MAX_REPAIRS: u32 = 2;
/// Where `stpr generate` writes predicates and the transcript.
pub const GENERATE_OUT: &str = "generated";
/// Where `stpr demo` writes its outputs.
pub const DEMO_OUT: &str = "demo-out";
