# Online stages: closed-loop simulation through verified.onnx, and figures from its log.


rule simulate:
    input:
        spec=spec_file,
        settings=settings_file,
        tube="artifacts/{case}/verified.onnx",
    output:
        mcap="artifacts/{case}/sim/{scenario}.mcap",
        summary="artifacts/{case}/sim/{scenario}.json",
    params:
        format=FORMAT_VERSIONS["simulation"],
    log:
        "artifacts/{case}/logs/simulate-{scenario}.log",
    benchmark:
        "artifacts/{case}/logs/simulate-{scenario}.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    shell:
        "pinstt simulate --case {input.settings:q} --tube {input.tube:q} --scenario {wildcards.scenario:q} "
        "-o {output.mcap:q} 2>&1 | tee {log:q}"


rule plot:
    input:
        "artifacts/{case}/sim/{scenario}.mcap",
    output:
        directory("artifacts/{case}/figures/{scenario}"),
    log:
        "artifacts/{case}/logs/plot-{scenario}.log",
    benchmark:
        "artifacts/{case}/logs/plot-{scenario}.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "pinstt plot {input:q} -o {output:q} 2>&1 | tee {log:q}"
