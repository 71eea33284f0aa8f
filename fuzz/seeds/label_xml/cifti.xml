<?xml version="1.0" encoding="UTF-8"?>
<CIFTI Version="2"><Matrix><MatrixIndicesMap AppliesToMatrixDimension="0" IndicesMapToDataType="CIFTI_INDEX_TYPE_LABELS">
<NamedMap><MapName>atlas</MapName><LabelTable>
<Label Key="0" Red="0" Green="0" Blue="0" Alpha="0">???</Label>
<Label Key="1" Red="1" Green="0.5" Blue="0" Alpha="1">liver</Label>
<Label Key="5" Red="0.2" Green="0.4" Blue="0.6" Alpha="1">left &amp; right</Label>
</LabelTable></NamedMap></MatrixIndicesMap></Matrix></CIFTI>
