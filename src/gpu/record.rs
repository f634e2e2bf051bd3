//! The GPU reduction record as one table: each field of a workgroup's sums declared once, with
//! its type and its combine rule, and everything that must agree with it made or checked from
//! it.
//!
//! From [`RECORD`] come the WGSL structs `Partial` (one workgroup's sums, read back by the host)
//! and `ThreadSums` (one thread's, then one subgroup's or the workgroup's), `partial_of` (one as
//! the other) and the combines that the entry points of `reduce_tree.wgsl` (the tree's workgroup
//! memory and steps) and `reduce_subgroups.wgsl` (the subgroup operations, the subgroups'
//! combine) use, spliced into the reduce module by `src/gpu/shaders.rs`; the host's combine of
//! the partials ([`PartialTotal`]); and the check of the host mirror `GpuPartial`
//! (`src/gpu/types.rs`: its size at compile time, its fields' names and offsets by
//! [`check_mirror`] in a test). What stays by hand is what each field means: its accumulation
//! over a thread's voxels (`thread_sums` in `reduce.wgsl`), its field in the mirror, and its
//! place in [`Sums`] ([`PartialTotal::sums`]).

use crate::mechanism::FAIL_SLOTS;
use crate::sums::{CellRange, Sums};
use std::fmt::Write;

/// How two values of a field combine (element by element for an array or a vector).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Combine {
    /// Their sum.
    Add,
    /// The smaller.
    Min,
    /// The larger.
    Max,
}

impl Combine {
    /// The WGSL expression of `a` and `b` combined.
    fn wgsl(self, a: &str, b: &str) -> String {
        match self {
            Combine::Add => format!("{a} + {b}"),
            Combine::Min => format!("min({a}, {b})"),
            Combine::Max => format!("max({a}, {b})"),
        }
    }

    /// The subgroup operation of the rule.
    fn subgroup(self) -> &'static str {
        match self {
            Combine::Add => "subgroupAdd",
            Combine::Min => "subgroupMin",
            Combine::Max => "subgroupMax",
        }
    }

    /// The workgroup atomic of the rule (u32 only).
    fn atomic(self) -> &'static str {
        match self {
            Combine::Add => "atomicAdd",
            Combine::Min => "atomicMin",
            Combine::Max => "atomicMax",
        }
    }

    /// The u32 that combines with any value to that value: where an atomic starts.
    fn u32_identity(self) -> u32 {
        match self {
            Combine::Add | Combine::Max => 0,
            Combine::Min => u32::MAX,
        }
    }
}

/// A field's scalar type (of each element, for an array or a vector): four bytes either way.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    U32,
    F32,
}

impl Scalar {
    fn wgsl(self) -> &'static str {
        match self {
            Scalar::U32 => "u32",
            Scalar::F32 => "f32",
        }
    }
}

/// Which of the two structs a field is in, and so which code fills it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stage {
    /// Summed over a thread's voxels by `reduce` (`thread_sums` in `reduce.wgsl`): a member of
    /// `ThreadSums`, combined over the workgroup, copied into `Partial` (`partial_of`), and
    /// combined over the workgroups by the host.
    Reduce,
    /// Of `ThreadSums` only: combined over the workgroup, then spent by `write_partial` (the
    /// nearest bad voxels of the workgroup's first two layers go to the region profile).
    ThreadOnly,
    /// Of `Partial` only: written by `refine` from its own sums (`write_refined`), zero until
    /// then; combined over the workgroups by the host.
    Refine,
}

/// How the tree (`reduce_tree.wgsl`) combines a `ThreadSums` member over the workgroup.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Tree {
    /// An array of WORKGROUP_SIZE in workgroup memory, halved in a fixed order of steps: the
    /// same f32 sums on every run.
    Steps,
    /// One workgroup atomic a word (u32 only, where the order cannot change the result): 4
    /// bytes of workgroup memory a word rather than 4 · WORKGROUP_SIZE, of the 16 KiB every
    /// adapter offers.
    Atomic,
}

/// One field of the record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field {
    /// Its name in WGSL, in `GpuPartial`, and in the tree's workgroup memory (`wg_NAME`).
    pub name: &'static str,
    pub scalar: Scalar,
    /// Its values: 1 a scalar, more an array (in `Partial`; see `vector`).
    pub count: usize,
    /// The prelude's constant that `count` is, if any, for the generated WGSL (`FAIL_SLOTS`).
    pub count_name: Option<&'static str>,
    /// In `ThreadSums`, a `vecN` (N = count, 2 to 4) rather than an array, for the thread's
    /// min and max of whole vectors (in `Partial` an array all the same, which has no padding).
    pub vector: bool,
    pub combine: Combine,
    pub stage: Stage,
    /// Ignored for [`Stage::Refine`], which is not in `ThreadSums`.
    pub tree: Tree,
    /// What it holds, for the comment in the generated WGSL.
    pub doc: &'static str,
}

impl Field {
    const fn new(name: &'static str, scalar: Scalar, combine: Combine, doc: &'static str) -> Self {
        Field {
            name,
            scalar,
            count: 1,
            count_name: None,
            vector: false,
            combine,
            stage: Stage::Reduce,
            tree: Tree::Steps,
            doc,
        }
    }
    /// An array of the prelude's constant `name`, whose value is `count`.
    const fn array(mut self, count: usize, name: &'static str) -> Self {
        self.count = count;
        self.count_name = Some(name);
        self
    }
    const fn vector(mut self, count: usize) -> Self {
        self.count = count;
        self.vector = true;
        self
    }
    const fn stage(mut self, stage: Stage) -> Self {
        self.stage = stage;
        self
    }
    const fn tree(mut self, tree: Tree) -> Self {
        self.tree = tree;
        self
    }

    /// In `Partial`, and so in the host mirror.
    pub const fn in_partial(&self) -> bool {
        !matches!(self.stage, Stage::ThreadOnly)
    }

    /// In `ThreadSums`.
    pub const fn in_thread_sums(&self) -> bool {
        !matches!(self.stage, Stage::Refine)
    }

    /// Its values in WGSL: the prelude's constant, or a u32 literal.
    fn wgsl_count(&self) -> String {
        match self.count_name {
            Some(name) => name.to_string(),
            None => format!("{}u", self.count),
        }
    }

    /// Its WGSL type in `Partial`.
    fn partial_type(&self) -> String {
        match self.count {
            1 => self.scalar.wgsl().to_string(),
            _ => format!("array<{}, {}>", self.scalar.wgsl(), self.wgsl_count()),
        }
    }

    /// Its WGSL type in `ThreadSums`.
    fn thread_type(&self) -> String {
        if self.vector {
            format!("vec{}<{}>", self.count, self.scalar.wgsl())
        } else {
            self.partial_type()
        }
    }

    /// `target = combine(a, b)` in WGSL, element by element for an array, where `a`, `b` and
    /// `target` are the field's place in expressions (an `{e}` in them stands for the element).
    fn combine_statement(&self, target: &str, a: &str, b: &str) -> String {
        if self.count > 1 && !self.vector {
            let at = |s: &str| s.replace("{e}", "[e]");
            format!(
                "for (var e = 0u; e < {}; e++) {{ {} = {}; }}",
                self.wgsl_count(),
                at(target),
                self.combine.wgsl(&at(a), &at(b))
            )
        } else {
            let at = |s: &str| s.replace("{e}", "");
            format!("{} = {};", at(target), self.combine.wgsl(&at(a), &at(b)))
        }
    }
}

use Combine::{Add, Max, Min};
use Scalar::{F32, U32};

/// The record: `Partial`'s fields in their order (the host mirror's), then those of
/// `ThreadSums` alone. A new per-design sum is a row here and its accumulation in
/// `thread_sums` (`reduce.wgsl`), then its field in `GpuPartial` (`src/gpu/types.rs`) and its
/// place in [`PartialTotal::sums`].
#[rustfmt::skip]
pub const RECORD: &[Field] = &[
    //         name                        type rule
    Field::new("feasible",                 U32, Add, "Voxels whose centre is feasible."),
    Field::new("boundary_feasible",        U32, Add, "Those of them in the outermost layer."),
    Field::new("sum_inv_cond",             F32, Add, "Σ 1/κ over them."),
    Field::new("max_abs_z",                F32, Max, "max |z| over them (0 when none)."),
    Field::new("fails",                    U32, Add, "Infeasible voxels by fail code − 1.")
        .array(FAIL_SLOTS, "FAIL_SLOTS"),
    Field::new("refined_voxels",           U32, Add,
        "The error estimates' sub-voxel sums (Sums::add_refined in src/sums.rs): the voxels \
         refined (0xffffffff: the workgroup's sums miss some threads), ...")
        .stage(Stage::Refine),
    Field::new("fraction_excess",          F32, Add, "... Σ(f − χ) ...")
        .stage(Stage::Refine),
    Field::new("fraction_excess_inv_cond", F32, Add, "... and Σ(f − χ)·w.")
        .stage(Stage::Refine),
    Field::new("cells_lo",                 U32, Min,
        "The box of the feasible voxels' (i, j, k): its low corner (0xffffffff when none) ...")
        .vector(3).tree(Tree::Atomic),
    Field::new("cells_hi",                 U32, Max, "... and its high corner (0 when none).")
        .vector(3).tree(Tree::Atomic),
    Field::new("bad_r2",                   F32, Min,
        "The nearest bad voxel in each of the workgroup's first two layers, as r² ...")
        .vector(2).stage(Stage::ThreadOnly),
    Field::new("bad_c",                    F32, Min, "... and max(|x|, |y|), ordered as bins.")
        .vector(2).stage(Stage::ThreadOnly),
];

const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// The table's rules, checked when the crate compiles.
const fn check_table(table: &[Field]) {
    let mut i = 0;
    let mut partial_done = false;
    while i < table.len() {
        let f = &table[i];
        assert!(f.count >= 1, "a record field has no values");
        assert!(
            !f.vector || (f.count >= 2 && f.count <= 4),
            "a vector field has 2 to 4 values"
        );
        assert!(
            !(f.in_thread_sums() && matches!(f.tree, Tree::Atomic))
                || matches!(f.scalar, Scalar::U32),
            "only u32 fields combine in workgroup atomics"
        );
        // Partial's fields first: the mirror's order is the table's.
        if !f.in_partial() {
            partial_done = true;
        }
        assert!(
            !(partial_done && f.in_partial()),
            "Partial's fields come before those of ThreadSums alone"
        );
        let mut j = 0;
        while j < i {
            assert!(
                !same(table[j].name, f.name),
                "two record fields share a name"
            );
            j += 1;
        }
        i += 1;
    }
}

const _: () = check_table(RECORD);

/// The 4-byte words of a `Partial`: its fields one after another (arrays of 4-byte scalars
/// have no padding), which is its size and the host mirror's.
pub const PARTIAL_WORDS: usize = {
    let mut words = 0;
    let mut i = 0;
    while i < RECORD.len() {
        if RECORD[i].in_partial() {
            words += RECORD[i].count;
        }
        i += 1;
    }
    words
};

/// Each word of a `Partial`: its field's scalar type and combine rule.
const WORD_RULES: [(Scalar, Combine); PARTIAL_WORDS] = {
    let mut words = [(Scalar::U32, Combine::Add); PARTIAL_WORDS];
    let (mut i, mut at) = (0, 0);
    while i < RECORD.len() {
        let f = &RECORD[i];
        let mut e = 0;
        while f.in_partial() && e < f.count {
            words[at] = (f.scalar, f.combine);
            at += 1;
            e += 1;
        }
        i += 1;
    }
    words
};

/// `Partial`'s fields with the word each starts at.
pub fn partial_layout() -> Vec<(Field, usize)> {
    let mut word = 0;
    RECORD
        .iter()
        .filter(|f| f.in_partial())
        .map(|f| {
            word += f.count;
            (*f, word - f.count)
        })
        .collect()
}

/// Whether a host mirror of `Partial`, given as its fields' (name, byte offset) in order and
/// its size, has the table's fields at the table's offsets, and nothing else; if not, what
/// differs.
pub fn check_mirror(fields: &[(&str, usize)], size: usize) -> Result<(), String> {
    let table: Vec<(&str, usize)> = partial_layout()
        .into_iter()
        .map(|(f, word)| (f.name, 4 * word))
        .collect();
    if fields != table {
        return Err(format!(
            "the mirror's fields (name, offset) {fields:?} are not the record table's {table:?} \
             (src/gpu/record.rs)"
        ));
    }
    if size != 4 * PARTIAL_WORDS {
        return Err(format!(
            "the mirror has {size} bytes, the record table {}",
            4 * PARTIAL_WORDS
        ));
    }
    Ok(())
}

/// The generated WGSL of the reduce module, before `reduce.wgsl`: `Partial`, `ThreadSums`,
/// `partial_of` (a thread's or workgroup's sums as a Partial, the refine fields 0) and
/// `combine_thread_sums`.
pub fn wgsl_record() -> String {
    let mut s = String::from(
        "// Generated from the record table in src/gpu/record.rs (one row a field: its type and \
         its\n// combine rule); reduce.wgsl and the sums' entry points use what follows.\n\n",
    );
    s.push_str("// Mirrors GpuPartial: the sums of one workgroup.\nstruct Partial {\n");
    for f in RECORD.iter().filter(|f| f.in_partial()) {
        let _ = writeln!(s, "{}    {}: {},", comment(f.doc), f.name, f.partial_type());
    }
    s.push_str("}\n\n");
    s.push_str(
        "// One thread's sums over its voxels (thread_sums), then a subgroup's or the \
         workgroup's.\nstruct ThreadSums {\n",
    );
    for f in thread_fields() {
        let _ = writeln!(s, "{}    {}: {},", comment(f.doc), f.name, f.thread_type());
    }
    s.push_str("}\n\n");
    s.push_str(
        "// The fields of Partial that ThreadSums holds; those of `refine` are 0 (write_refined \
         sets\n// them).\nfn partial_of(s: ThreadSums) -> Partial {\n    var p: Partial;\n",
    );
    for f in RECORD.iter().filter(|f| f.stage == Stage::Reduce) {
        if f.vector {
            let parts: Vec<String> = (0..f.count).map(|e| format!("s.{}[{e}]", f.name)).collect();
            let _ = writeln!(
                s,
                "    p.{} = {}({});",
                f.name,
                f.partial_type(),
                parts.join(", ")
            );
        } else {
            let _ = writeln!(s, "    p.{0} = s.{0};", f.name);
        }
    }
    s.push_str("    return p;\n}\n\n");
    s.push_str(
        "// a and b together, each field by its rule.\nfn combine_thread_sums(a: ThreadSums, b: \
         ThreadSums) -> ThreadSums {\n    var c: ThreadSums;\n",
    );
    for f in thread_fields() {
        let n = f.name;
        let _ = writeln!(
            s,
            "    {}",
            f.combine_statement(
                &format!("c.{n}{{e}}"),
                &format!("a.{n}{{e}}"),
                &format!("b.{n}{{e}}")
            )
        );
    }
    s.push_str("    return c;\n}\n");
    s
}

/// `text` as WGSL comment lines in a struct, within 100 columns.
fn comment(text: &str) -> String {
    let mut out = String::new();
    let mut line = String::from("    //");
    for word in text.split_whitespace() {
        if line.chars().count() + 1 + word.chars().count() > 100 {
            out.push_str(&line);
            out.push('\n');
            line = String::from("    //");
        }
        line.push(' ');
        line.push_str(word);
    }
    out.push_str(&line);
    out.push('\n');
    out
}

fn thread_fields() -> impl Iterator<Item = &'static Field> {
    RECORD.iter().filter(|f| f.in_thread_sums())
}

/// The generated WGSL before `reduce_subgroups.wgsl`: `subgroup_sums`, each field by its
/// rule's subgroup operation.
pub fn wgsl_subgroups() -> String {
    let mut s = String::from(
        "// Generated from the record table in src/gpu/record.rs.\n\n// The sums of a subgroup's \
         threads, in every invocation of it.\nfn subgroup_sums(s: ThreadSums) -> ThreadSums {\n    \
         var c: ThreadSums;\n",
    );
    for f in thread_fields() {
        let op = f.combine.subgroup();
        if f.count > 1 && !f.vector {
            let _ = writeln!(
                s,
                "    for (var e = 0u; e < {}; e++) {{ c.{1}[e] = {op}(s.{1}[e]); }}",
                f.wgsl_count(),
                f.name
            );
        } else {
            let _ = writeln!(s, "    c.{0} = {op}(s.{0});", f.name);
        }
    }
    s.push_str("    return c;\n}\n");
    s
}

/// The generated WGSL before `reduce_tree.wgsl`: the tree's workgroup memory (`wg_NAME`, an
/// array of WORKGROUP_SIZE or atomics, by the field's [`Tree`]) and its four steps: `tree_put`
/// (thread t's sums into the arrays; thread 0 starts the atomics), `tree_atomics` (a thread's
/// sums into the atomics, after a barrier), `tree_step` (element t + stride into t) and
/// `tree_total` (the workgroup's sums, after the last step's barrier).
pub fn wgsl_tree() -> String {
    let mut s = String::from(
        "// Generated from the record table in src/gpu/record.rs.\n\n// The tree's workgroup \
         memory: a field combined in steps has an array of WORKGROUP_SIZE,\n// one combined in \
         atomics an atomic a word.\n",
    );
    for f in thread_fields() {
        match f.tree {
            Tree::Steps => {
                let _ = writeln!(
                    s,
                    "var<workgroup> wg_{}: array<{}, WORKGROUP_SIZE>;",
                    f.name,
                    f.thread_type()
                );
            }
            Tree::Atomic if f.count == 1 => {
                let _ = writeln!(s, "var<workgroup> wg_{}: atomic<u32>;", f.name);
            }
            Tree::Atomic => {
                let _ = writeln!(
                    s,
                    "var<workgroup> wg_{}: array<atomic<u32>, {}>;",
                    f.name, f.count
                );
            }
        }
    }
    let atomic = |f: &Field| -> Vec<(String, String)> {
        (0..f.count)
            .map(|e| {
                if f.count == 1 {
                    (format!("&wg_{}", f.name), format!("s.{}", f.name))
                } else {
                    (format!("&wg_{}[{e}]", f.name), format!("s.{}[{e}]", f.name))
                }
            })
            .collect()
    };
    s.push_str(
        "\n// Thread t's sums into the arrays; thread 0 starts the atomics (read after a \
         barrier).\nfn tree_put(t: u32, s: ThreadSums) {\n",
    );
    for f in thread_fields().filter(|f| f.tree == Tree::Steps) {
        let _ = writeln!(s, "    wg_{0}[t] = s.{0};", f.name);
    }
    s.push_str("    if (t == 0u) {\n");
    for f in thread_fields().filter(|f| f.tree == Tree::Atomic) {
        for (at, _) in atomic(f) {
            let _ = writeln!(
                s,
                "        atomicStore({at}, {:#x}u);",
                f.combine.u32_identity()
            );
        }
    }
    s.push_str("    }\n}\n\n");
    s.push_str(
        "// A thread's sums into the atomics (after the barrier that follows tree_put).\nfn \
         tree_atomics(s: ThreadSums) {\n",
    );
    for f in thread_fields().filter(|f| f.tree == Tree::Atomic) {
        for (at, value) in atomic(f) {
            let _ = writeln!(s, "    {}({at}, {value});", f.combine.atomic());
        }
    }
    s.push_str("}\n\n");
    s.push_str(
        "// One step of the tree: element t + stride into element t.\nfn tree_step(t: u32, \
         stride: u32) {\n",
    );
    for f in thread_fields().filter(|f| f.tree == Tree::Steps) {
        let n = f.name;
        let _ = writeln!(
            s,
            "    {}",
            f.combine_statement(
                &format!("wg_{n}[t]{{e}}"),
                &format!("wg_{n}[t]{{e}}"),
                &format!("wg_{n}[t + stride]{{e}}")
            )
        );
    }
    s.push_str("}\n\n");
    s.push_str(
        "// The workgroup's sums, once the last step's barrier has passed.\nfn tree_total() -> \
         ThreadSums {\n    var s: ThreadSums;\n",
    );
    for f in thread_fields() {
        match f.tree {
            Tree::Steps => {
                let _ = writeln!(s, "    s.{0} = wg_{0}[0];", f.name);
            }
            Tree::Atomic => {
                for (at, value) in atomic(f) {
                    let _ = writeln!(s, "    {value} = atomicLoad({at});");
                }
            }
        }
    }
    s.push_str("    return s;\n}\n");
    s
}

/// The host's running total of a job's workgroup partials, word for word: each u32 widened to
/// u64 and each f32 to f64, combined by its field's rule in the order the partials come (so
/// that the f64 sums do not depend on how the jobs were packed into dispatches).
#[derive(Debug, Clone, PartialEq)]
pub struct PartialTotal {
    /// The u32 words' totals (0 where the word is an f32).
    counts: [u64; PARTIAL_WORDS],
    /// The f32 words' totals (0 where the word is a u32).
    reals: [f64; PARTIAL_WORDS],
}

impl Default for PartialTotal {
    fn default() -> Self {
        Self::new()
    }
}

impl PartialTotal {
    /// No partial yet: each word at its rule's start (a sum at 0, a minimum at the largest
    /// value, a maximum at 0: the record's maxima are of quantities >= 0, as in `thread_sums`).
    pub fn new() -> Self {
        let mut t = PartialTotal {
            counts: [0; PARTIAL_WORDS],
            reals: [0.0; PARTIAL_WORDS],
        };
        for (w, &(scalar, rule)) in WORD_RULES.iter().enumerate() {
            match (scalar, rule) {
                (Scalar::U32, rule) => t.counts[w] = u64::from(rule.u32_identity()),
                (Scalar::F32, Combine::Min) => t.reals[w] = f64::INFINITY,
                (Scalar::F32, _) => t.reals[w] = 0.0,
            }
        }
        t
    }

    /// Adds one workgroup's partial, given as its words (`GpuPartial`'s bytes).
    pub fn add(&mut self, partial: &[u32; PARTIAL_WORDS]) {
        for (w, &(scalar, rule)) in WORD_RULES.iter().enumerate() {
            match scalar {
                Scalar::U32 => {
                    let (a, b) = (self.counts[w], u64::from(partial[w]));
                    self.counts[w] = match rule {
                        Combine::Add => a + b,
                        Combine::Min => a.min(b),
                        Combine::Max => a.max(b),
                    };
                }
                Scalar::F32 => {
                    let (a, b) = (self.reals[w], f64::from(f32::from_bits(partial[w])));
                    self.reals[w] = match rule {
                        Combine::Add => a + b,
                        Combine::Min => a.min(b),
                        Combine::Max => a.max(b),
                    };
                }
            }
        }
    }

    /// The words of the field `name`, which must be a `Partial` field of that scalar type.
    fn words(&self, name: &str, scalar: Scalar) -> std::ops::Range<usize> {
        let (f, word) = partial_layout()
            .into_iter()
            .find(|(f, _)| f.name == name)
            .unwrap_or_else(|| panic!("no field {name} in Partial (src/gpu/record.rs)"));
        assert_eq!(f.scalar, scalar, "{name} is of another type");
        word..word + f.count
    }

    /// The total of the u32 field `name`, element by element.
    pub fn counts(&self, name: &str) -> &[u64] {
        &self.counts[self.words(name, Scalar::U32)]
    }

    /// The total of the f32 field `name`, element by element.
    pub fn reals(&self, name: &str) -> &[f64] {
        &self.reals[self.words(name, Scalar::F32)]
    }

    /// The job's [`Sums`]. `mirrored_rows`: the grid's rows when it was evaluated by halves
    /// (`crate::symmetry`), whose box of feasible cells then takes in the mirror rows.
    pub fn sums(&self, mirrored_rows: Option<u32>) -> Sums {
        let count = |name| self.counts(name)[0];
        let real = |name| self.reals(name)[0];
        let corner = |name| -> [u32; 3] { std::array::from_fn(|a| self.counts(name)[a] as u32) };
        let feasible = count("feasible");
        let fails = self.counts("fails");
        Sums {
            feasible,
            sum_inv_cond: real("sum_inv_cond"),
            max_abs_z: real("max_abs_z"),
            fail_counts: std::array::from_fn(|r| fails[r]),
            boundary_feasible: count("boundary_feasible"),
            fraction_excess: real("fraction_excess"),
            fraction_excess_inv_cond: real("fraction_excess_inv_cond"),
            refined_voxels: count("refined_voxels"),
            inv_cond_error: 0.0,
            feasible_cells: (feasible > 0).then(|| {
                let (lo, hi) = (corner("cells_lo"), corner("cells_hi"));
                match mirrored_rows {
                    Some(ny) => CellRange {
                        lo: [lo[0], lo[1].min(ny - 1 - hi[1]), lo[2]],
                        hi: [hi[0], hi[1].max(ny - 1 - lo[1]), hi[2]],
                    },
                    None => CellRange { lo, hi },
                }
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A partial whose word w holds `value(field, element)`.
    fn partial(value: impl Fn(&Field, usize) -> u32) -> [u32; PARTIAL_WORDS] {
        let mut p = [0; PARTIAL_WORDS];
        for (f, word) in partial_layout() {
            for e in 0..f.count {
                p[word + e] = value(&f, e);
            }
        }
        p
    }

    #[test]
    fn the_total_combines_each_word_by_its_fields_rule() {
        // Two partials: every u32 word 3 then 5, every f32 word 0.5 then 0.25.
        let a = partial(|f, _| match f.scalar {
            Scalar::U32 => 3,
            Scalar::F32 => 0.5f32.to_bits(),
        });
        let b = partial(|f, _| match f.scalar {
            Scalar::U32 => 5,
            Scalar::F32 => 0.25f32.to_bits(),
        });
        let mut t = PartialTotal::new();
        t.add(&a);
        t.add(&b);
        for (f, _) in partial_layout() {
            match f.scalar {
                Scalar::U32 => {
                    let want = match f.combine {
                        Add => 8,
                        Min => 3,
                        Max => 5,
                    };
                    assert_eq!(t.counts(f.name), vec![want; f.count], "{}", f.name);
                }
                Scalar::F32 => {
                    let want = match f.combine {
                        Add => 0.75,
                        Min => 0.25,
                        Max => 0.5,
                    };
                    assert_eq!(t.reals(f.name), vec![want; f.count], "{}", f.name);
                }
            }
        }
    }

    /// The words of a Partial field.
    fn span(name: &str) -> std::ops::Range<usize> {
        let (f, word) = partial_layout()
            .into_iter()
            .find(|(f, _)| f.name == name)
            .unwrap();
        word..word + f.count
    }

    /// Each partial read alone into Sums (its box only where it has a feasible voxel, mirrored
    /// where the grid went by halves) and merged in order: the host's combine before the table.
    fn merged_one_by_one(partials: &[[u32; PARTIAL_WORDS]], rows: Option<u32>) -> Sums {
        let mut sums = Sums::default();
        for p in partials {
            let u = |name| p[span(name).start];
            let f = |name| f64::from(f32::from_bits(p[span(name).start]));
            let corner = |name| -> [u32; 3] { p[span(name)].try_into().unwrap() };
            let fails = &p[span("fails")];
            sums.merge(&Sums {
                feasible: u64::from(u("feasible")),
                sum_inv_cond: f("sum_inv_cond"),
                max_abs_z: f("max_abs_z"),
                fail_counts: std::array::from_fn(|r| u64::from(fails[r])),
                boundary_feasible: u64::from(u("boundary_feasible")),
                fraction_excess: f("fraction_excess"),
                fraction_excess_inv_cond: f("fraction_excess_inv_cond"),
                refined_voxels: u64::from(u("refined_voxels")),
                inv_cond_error: 0.0,
                feasible_cells: (u("feasible") > 0).then(|| {
                    let (lo, hi) = (corner("cells_lo"), corner("cells_hi"));
                    match rows {
                        Some(ny) => CellRange {
                            lo: [lo[0], lo[1].min(ny - 1 - hi[1]), lo[2]],
                            hi: [hi[0], hi[1].max(ny - 1 - lo[1]), hi[2]],
                        },
                        None => CellRange { lo, hi },
                    }
                }),
            });
        }
        sums
    }

    #[test]
    fn the_total_of_partials_equals_them_merged_one_by_one_bit_for_bit() {
        // Random partials as the shader writes them (f32 sums whose f64 total depends on the
        // order, a third of them with no feasible voxel and so an empty box), on a grid of 40
        // rows evaluated whole and by halves (20 rows).
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move |n: u32| {
            seed = seed
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            ((seed >> 33) as u32) % n
        };
        let mut partials = Vec::new();
        for _ in 0..300 {
            let empty = next(3) == 0;
            let mut p = [0u32; PARTIAL_WORDS];
            let real = |v: u32| (v as f32 / 7.0 + 0.1).to_bits();
            if !empty {
                p[span("feasible")][0] = 1 + next(2000);
                p[span("boundary_feasible")][0] = next(3);
                p[span("sum_inv_cond")][0] = real(next(100_000));
                p[span("max_abs_z")][0] = real(next(1000));
                let lo = [next(30), next(20), next(30)];
                p[span("cells_lo")].copy_from_slice(&lo);
                p[span("cells_hi")].copy_from_slice(&[
                    lo[0] + next(10),
                    19 - next(20 - lo[1]),
                    lo[2] + next(10),
                ]);
            } else {
                p[span("cells_lo")].copy_from_slice(&[u32::MAX; 3]);
            }
            for w in span("fails") {
                p[w] = next(500);
            }
            p[span("refined_voxels")][0] = next(40);
            p[span("fraction_excess")][0] = real(next(5000));
            p[span("fraction_excess_inv_cond")][0] = (-f32::from_bits(real(next(5000)))).to_bits();
            partials.push(p);
        }
        for rows in [None, Some(40)] {
            let mut total = PartialTotal::new();
            for p in &partials {
                total.add(p);
            }
            let want = merged_one_by_one(&partials, rows);
            let got = total.sums(rows);
            assert_eq!(got, want, "{rows:?}");
            assert_eq!(got.sum_inv_cond.to_bits(), want.sum_inv_cond.to_bits());
            assert_eq!(
                got.fraction_excess.to_bits(),
                want.fraction_excess.to_bits()
            );
        }
        // No partial with a feasible voxel: no box, whatever the corners hold.
        let empty: Vec<_> = partials
            .iter()
            .filter(|p| p[span("feasible")][0] == 0)
            .copied()
            .collect();
        let mut total = PartialTotal::new();
        for p in &empty {
            total.add(p);
        }
        assert_eq!(total.sums(Some(40)), merged_one_by_one(&empty, Some(40)));
        assert_eq!(total.sums(Some(40)).feasible_cells, None);
    }

    #[test]
    fn a_mirror_that_differs_from_the_table_is_refused() {
        let table: Vec<(&str, usize)> = partial_layout()
            .into_iter()
            .map(|(f, word)| (f.name, 4 * word))
            .collect();
        let size = 4 * PARTIAL_WORDS;
        assert_eq!(check_mirror(&table, size), Ok(()));
        // A field the mirror lacks, one it has beyond the table, one out of place, a size.
        let missing = &table[..table.len() - 1];
        assert!(check_mirror(missing, size - 12).is_err());
        let mut extra = table.clone();
        extra.push(("new_sum", size));
        assert!(check_mirror(&extra, size + 4).is_err());
        let mut moved = table.clone();
        moved[1].1 += 4;
        assert!(check_mirror(&moved, size).is_err());
        assert!(check_mirror(&table, size + 4).is_err());
    }

    #[test]
    fn the_partial_fields_come_first_and_fill_the_words() {
        let layout = partial_layout();
        let last = layout.last().unwrap();
        assert_eq!(last.1 + last.0.count, PARTIAL_WORDS);
        assert_eq!(
            RECORD
                .iter()
                .take(layout.len())
                .copied()
                .collect::<Vec<_>>(),
            layout.iter().map(|(f, _)| *f).collect::<Vec<_>>()
        );
        // The fail counts have one slot a fail code of any mechanism.
        let fails = RECORD.iter().find(|f| f.name == "fails").unwrap();
        assert_eq!(fails.count, FAIL_SLOTS);
    }
}
