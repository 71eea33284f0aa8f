#!/usr/bin/env bash
# Runs every fuzz target for SECONDS (default 620) one after another, each
# seeded from seeds/, and writes a summary line per target to logs/summary.
# TARGETS="nrrd mgz" picks some. Needs the nightly toolchain and cargo-fuzz (`cargo install cargo-fuzz`).
set -u
cd "$(dirname "$0")"
secs=${1:-620}
mkdir -p logs corpus
for t in ${TARGETS:-scn scn_gz nifti nifti_gz nifti_pair colors nrrd metaimage mgz label_xml dicom rtstruct dose batch_list}; do
  seeds=seeds/${t%_gz}
  mkdir -p corpus/$t
  cp -n $seeds/* corpus/$t/ 2>/dev/null
  start=$(date +%s)
  cargo +nightly fuzz run --release $t corpus/$t -- -max_total_time=$secs -rss_limit_mb=2048 -max_len=8192 \
    > logs/$t.log 2>&1
  rc=$?
  end=$(date +%s)
  runs=$(grep -oE '#[0-9]+' logs/$t.log | tail -1)
  echo "$t: exit $rc, $((end - start)) s, last exec count ${runs:-?}, corpus $(ls corpus/$t | wc -l) files, artifacts: $(ls artifacts/$t 2>/dev/null | wc -l)" >> logs/summary
done
