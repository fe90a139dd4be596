//! One module per command or command group. A command module uses the leaf modules (`cli`,
//! `data`, `output`, `plot`, `progress`) and the core, never another command module.

pub(crate) mod bench;
pub(crate) mod bench_focus;
pub(crate) mod depth;
pub(crate) mod generate;
pub(crate) mod lightfield;
pub(crate) mod reproduce_refocus;
pub(crate) mod reproduce_selection;
pub(crate) mod select;
pub(crate) mod synth;
