# Offline stages: sample, train, verify, export. Each output carries its provenance; the
# format versions are params, so a new artifact format reruns the rules that write it.


rule sample:
    input:
        spec="specs/{case}.stl",
        settings="specs/{case}.yaml",
    output:
        "artifacts/{case}/collocation.npz",
    params:
        format=FORMAT_VERSIONS["collocation"],
    log:
        "artifacts/{case}/logs/sample.log",
    benchmark:
        "artifacts/{case}/logs/sample.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    shell:
        "pinstt sample --case {input.settings} -o {output} 2>&1 | tee {log}"


rule train:
    input:
        spec="specs/{case}.stl",
        settings="specs/{case}.yaml",
        collocation="artifacts/{case}/collocation.npz",
    output:
        tube="artifacts/{case}/tube.pt",
        log="artifacts/{case}/logs/train.mcap",
    params:
        format=FORMAT_VERSIONS["tube"],
        extra=config.get("train_args", ""),
    log:
        "artifacts/{case}/logs/train.log",
    benchmark:
        "artifacts/{case}/logs/train.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    shell:
        "pinstt train --case {input.settings} --collocation {input.collocation} "
        "-o {output.tube} --log {output.log} {params.extra} 2>&1 | tee {log}"


rule verify:
    input:
        spec="specs/{case}.stl",
        settings="specs/{case}.yaml",
        tube="artifacts/{case}/tube.pt",
    output:
        certificate="artifacts/{case}/certificate.json",
        log="artifacts/{case}/logs/verify.mcap",
    params:
        format=FORMAT_VERSIONS["certificate"],
    log:
        "artifacts/{case}/logs/verify.log",
    benchmark:
        "artifacts/{case}/logs/verify.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    shell:
        "pinstt verify --case {input.settings} --tube {input.tube} -o {output.certificate} "
        "--log {output.log} 2>&1 | tee {log}"


rule export:
    input:
        tube="artifacts/{case}/tube.pt",
        certificate="artifacts/{case}/certificate.json",
    output:
        "artifacts/{case}/verified.onnx",
    params:
        format=FORMAT_VERSIONS["onnx"],
    log:
        "artifacts/{case}/logs/export.log",
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "pinstt export --tube {input.tube} --certificate {input.certificate} -o {output} "
        "2>&1 | tee {log}"
