//! `synth`: the dataset farm's command line. See `synth --help`.
fn main() -> std::process::ExitCode {
    dexfarm::cli::main()
}
