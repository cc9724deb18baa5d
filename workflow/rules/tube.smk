# Offline stages: plan (when the case warm-starts from it), sample, train, verify, export. Each output carries its provenance; the
# format versions are params, so a new artifact format reruns the rules that write it.
# Every stage's MCAP log is declared under log:, not output:, so that Snakemake keeps it when
# the stage fails (outputs of a failed job are deleted) and the run can still be reviewed.


rule sample:
    input:
        spec=spec_file,
        settings=settings_file,
    output:
        collocation="artifacts/{case}/collocation.npz",
    params:
        format=FORMAT_VERSIONS["collocation"],
    log:
        text="artifacts/{case}/logs/sample.log",
        mcap="artifacts/{case}/logs/sample.mcap",
    benchmark:
        "artifacts/{case}/logs/sample.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    shell:
        "pinstt sample --case {input.settings:q} -o {output.collocation:q} --log {log.mcap:q} "
        "2>&1 | tee {log.text:q}"


rule plan:
    input:
        spec=spec_file,
        settings=settings_file,
    output:
        plan="artifacts/{case}/plan.npz",
    params:
        format=FORMAT_VERSIONS["plan"],
        optional=plan_optional,
    log:
        text="artifacts/{case}/logs/plan.log",
        mcap="artifacts/{case}/logs/plan.mcap",
    benchmark:
        "artifacts/{case}/logs/plan.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    shell:
        "pinstt plan --case {input.settings:q} -o {output.plan:q} --log {log.mcap:q} "
        "{params.optional:q} 2>&1 | tee {log.text:q}"


rule train:
    input:
        unpack(plan_input),
        spec=spec_file,
        settings=settings_file,
        collocation="artifacts/{case}/collocation.npz",
    output:
        tube="artifacts/{case}/tube.npz",
    params:
        format=FORMAT_VERSIONS["tube"],
        extra=train_arguments(config.get("train_args", "")),  # allow-listed flags
        plan=plan_argument,
    log:
        # the MCAP training log is a log, not an output: Snakemake keeps it when training
        # fails (e.g. an infeasible task), so the run can be reviewed in Foxglove
        text="artifacts/{case}/logs/train.log",
        mcap="artifacts/{case}/logs/train.mcap",
    benchmark:
        "artifacts/{case}/logs/train.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    shell:
        "pinstt train --case {input.settings:q} --collocation {input.collocation:q} "
        "-o {output.tube:q} --log {log.mcap:q} {params.plan:q} {params.extra:q} 2>&1 | tee {log.text:q}"


rule verify:
    input:
        spec=spec_file,
        settings=settings_file,
        tube="artifacts/{case}/tube.npz",
    output:
        certificate="artifacts/{case}/certificate.json",
    params:
        format=FORMAT_VERSIONS["certificate"],
    log:
        # kept when the certificate fails (exit 4): the per-cell margins show where and why
        text="artifacts/{case}/logs/verify.log",
        mcap="artifacts/{case}/logs/verify.mcap",
    benchmark:
        "artifacts/{case}/logs/verify.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=2000,
        runtime=30,
    shell:
        "pinstt verify --case {input.settings:q} --tube {input.tube:q} -o {output.certificate:q} "
        "--log {log.mcap:q} 2>&1 | tee {log.text:q}"


rule export:
    input:
        spec=spec_file,
        settings=settings_file,
        tube="artifacts/{case}/tube.npz",
        certificate="artifacts/{case}/certificate.json",
    output:
        onnx="artifacts/{case}/verified.onnx",
    params:
        format=FORMAT_VERSIONS["onnx"],
    log:
        text="artifacts/{case}/logs/export.log",
        mcap="artifacts/{case}/logs/export.mcap",
    benchmark:
        "artifacts/{case}/logs/export.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "pinstt export --case {input.settings:q} --tube {input.tube:q} --certificate {input.certificate:q} -o {output.onnx:q} "
        "--log {log.mcap:q} 2>&1 | tee {log.text:q}"



rule controller:
    # the C controller of the certified tube (docs/controller-on-robot.md): the same custody
    # checks as export, then compiled with the system C compiler and checked before it is written
    input:
        spec=spec_file,
        settings=settings_file,
        tube="artifacts/{case}/tube.npz",
        certificate="artifacts/{case}/certificate.json",
    output:
        source="artifacts/{case}/controller/controller.c",
        header="artifacts/{case}/controller/controller.h",
    params:
        format=FORMAT_VERSIONS["controller"],
        folder=lambda wildcards: f"artifacts/{wildcards.case}/controller",
    log:
        text="artifacts/{case}/logs/controller.log",
        mcap="artifacts/{case}/logs/controller.mcap",
    benchmark:
        "artifacts/{case}/logs/controller.benchmark.tsv"
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    shell:
        "pinstt export --case {input.settings:q} --tube {input.tube:q} --certificate {input.certificate:q} "
        "--controller {params.folder:q} --log {log.mcap:q} 2>&1 | tee {log.text:q}"
