fn main() -> std::process::ExitCode {
    jetsde::cli::main()
}
