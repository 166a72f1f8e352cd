fn main() {
    std::process::exit(jampipe::cli::main());
}
