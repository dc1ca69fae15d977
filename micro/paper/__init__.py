"""The reference paper's uniaxial campaign (Chan et al. 2022): its tables and statements as data
(``paper.toml``), its configurations as cases (``presets``), the campaign over them (``campaign``,
``icebond micro paper``) and its judgement against the paper's statements (``report``)."""
