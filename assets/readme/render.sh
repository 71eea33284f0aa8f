#!/usr/bin/env bash
# Renders the README's pictures again, all but viewer.png, a screenshot of
# the viewer under Xvfb, taken by hand:
#   xvfb-run -a -s "-screen 0 1280x800x24" bash -c "$S view $D/aal.nii.gz \
#     --colors $D/aal.nii.lut --tilt 60 --spin -120 & sleep 20; \
#     import -window root $R/viewer.png; kill %1"
# Run it from the repository root after
# `cargo build --release`, with ../shared/data present; the pictures side by
# side are joined with ImageMagick's `convert`. Nothing here runs in CI.
set -euo pipefail
S=${SURFCAST:-target/release/surfcast}
D=../shared/data
R=assets/readme
t=$(mktemp -d)
trap 'rm -rf "$t"' EXIT
render() { "$S" render "$@" -q; }

skin=("$D/cranium_labels.scn" --tilt 90 --spin -30)
bone=("$D/cranium_labels.scn" --tilt 90 --spin 30 --show 2)
ct=("$D/cranium_ct.scn" --threshold 1250 --tilt 90 --spin 30)

# The gallery: skin, bone alone, and the AAL atlas, smooth.
render "${skin[@]}" --size 312 -o "$t/g1.png"
render "${bone[@]}" --size 312 -o "$t/g2.png"
render "$D/aal.nii.gz" --view left --spin -30 --frame objects --zoom 0.8 --size 312 -o "$t/g3.png"
convert "$t/g1.png" "$t/g2.png" "$t/g3.png" +append "$R/gallery.png"

# Voxel (left) and smooth (right), a row each: skin, bone, the CT at 1250.
for row in skin bone ct; do
    declare -n args=$row
    for mode in voxel smooth; do
        render "${args[@]}" --surface "$mode" --size 300 -o "$t/${row}_$mode.png"
    done
    convert "$t/${row}_voxel.png" "$t/${row}_smooth.png" +append "$t/$row.png"
done
convert "$t/skin.png" "$t/bone.png" "$t/ct.png" -append "$R/modes.png"

# A label map's smooth surfaces: its filtered masks (left), and placed by
# the CT it was thresholded from (right).
for place in labels scene; do
    render "$D/cranium_labels.scn" --scene "$D/cranium_ct.scn" --place "$place" --show 2 \
        --view anterior --spin 25 --tilt -10 --frame objects --zoom 1.05 --size 340 -o "$t/place_$place.png"
done
convert "$t/place_labels.png" "$t/place_scene.png" +append "$R/placement.png"

# The README's first render, in both modes.
for mode in voxel smooth; do
    render assets/headsq_ct.scn --threshold 500,1150 --tilt 90 --size 384 --surface "$mode" -o "$t/headsq_$mode.png"
done
convert "$t/headsq_voxel.png" "$t/headsq_smooth.png" +append "$R/headsq_modes.png"

# Opacity and cuts, as the README's commands give them.
render "$D/cranium_labels.scn" --tilt 90 --spin 30 --opacity 1=0.3 --size 384 -o "$R/skin_translucent.png"
render "$D/cranium_labels.scn" --tilt 90 --spin 90 --clip 1,0,0,0 --size 384 -o "$R/mid_sagittal_cut.png"

# Figures: the montage, the legend and scale bar, and the turntable.
render "$D/cranium_labels.scn" --show 2 --color 2=f0e6d2 \
    --views anterior,left,superior,inferior --grid 2x2 --size 320 --frame objects \
    --background ffffff --orientation-labels --supersample 3 -o "$R/montage.png"
render "$D/aal.nii.gz" --colors "$D/aal.nii.lut" \
    --show Precentral_L,Postcentral_L,Frontal_Mid_L,Temporal_Sup_L,Temporal_Mid_L,Parietal_Inf_L,Occipital_Mid_L \
    --view left --frame objects --width 560 --height 360 --background ffffff --outlines --legend --scale-bar \
    -o "$R/legend.png"
"$S" turntable "$D/cranium_labels.scn" --show 2 --color 2=f0e6d2 --view anterior \
    --frame objects --size 256 --frames 36 --background ffffff -o "$R/turntable.gif" -q
# Isodoses of a synthetic plan on the cranium (plan.py, which needs pydicom
# and numpy), cut open at the target.
if python3 -c "import pydicom, numpy" 2>/dev/null; then
    python3 "$R/plan.py" "$t/plan"
    render "$t/plan/ct000.dcm" --threshold 1,2 --dose "$t/plan/RD.dcm" --isodose 20,50,57 --opacity 1=0.3 \
        --crop ":,:,:70" --view superior --tilt -30 --size 384 -o "$R/isodose.png"
else
    echo "isodose.png not rendered: plan.py needs pydicom and numpy" >&2
fi
echo "rendered the README's pictures into $R"
