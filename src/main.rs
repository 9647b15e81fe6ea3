fn main() -> std::process::ExitCode {
    wingstrike::cli::main()
}
