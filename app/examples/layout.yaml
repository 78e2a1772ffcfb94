# An example shop: 6 aisle rows of 12 looms, each creel holding 4 bobbins (positions 1-4 from the top).
# Schema and every key: docs/layout.md.
defaults:
  bobbin_type: cotton-ne30
  low_pct: 25        # yarn left, % of a full package, at which a spindle is 'low'
  critical_pct: 10   # ... and 'critical'
  empty_margin_mm: 1.0
bobbin_types:
  cotton-ne30:
    core_radius_mm: 19.0
    full_radius_mm: 110.0
    package_height_mm: 150.0
    tex: 19.7
    density_g_cm3: 0.45
  polyester-150d:
    core_radius_mm: 21.0
    full_radius_mm: 95.0
    package_height_mm: 140.0
    tex: 16.7
    density_g_cm3: 0.60
machines:
  - id: L01-01
    row: 1
    column: 1
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-02
    row: 1
    column: 2
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-03
    row: 1
    column: 3
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-04
    row: 1
    column: 4
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-05
    row: 1
    column: 5
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-06
    row: 1
    column: 6
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-07
    row: 1
    column: 7
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-08
    row: 1
    column: 8
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-09
    row: 1
    column: 9
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-10
    row: 1
    column: 10
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-11
    row: 1
    column: 11
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L01-12
    row: 1
    column: 12
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-01
    row: 2
    column: 1
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-02
    row: 2
    column: 2
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-03
    row: 2
    column: 3
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-04
    row: 2
    column: 4
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-05
    row: 2
    column: 5
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-06
    row: 2
    column: 6
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-07
    row: 2
    column: 7
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-08
    row: 2
    column: 8
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-09
    row: 2
    column: 9
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-10
    row: 2
    column: 10
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-11
    row: 2
    column: 11
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L02-12
    row: 2
    column: 12
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-01
    row: 3
    column: 1
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-02
    row: 3
    column: 2
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-03
    row: 3
    column: 3
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-04
    row: 3
    column: 4
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-05
    row: 3
    column: 5
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-06
    row: 3
    column: 6
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-07
    row: 3
    column: 7
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-08
    row: 3
    column: 8
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-09
    row: 3
    column: 9
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-10
    row: 3
    column: 10
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-11
    row: 3
    column: 11
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L03-12
    row: 3
    column: 12
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-01
    row: 4
    column: 1
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-02
    row: 4
    column: 2
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-03
    row: 4
    column: 3
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-04
    row: 4
    column: 4
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-05
    row: 4
    column: 5
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-06
    row: 4
    column: 6
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-07
    row: 4
    column: 7
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-08
    row: 4
    column: 8
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-09
    row: 4
    column: 9
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-10
    row: 4
    column: 10
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-11
    row: 4
    column: 11
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L04-12
    row: 4
    column: 12
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-01
    row: 5
    column: 1
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-02
    row: 5
    column: 2
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-03
    row: 5
    column: 3
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-04
    row: 5
    column: 4
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-05
    row: 5
    column: 5
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-06
    row: 5
    column: 6
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-07
    row: 5
    column: 7
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-08
    row: 5
    column: 8
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-09
    row: 5
    column: 9
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-10
    row: 5
    column: 10
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-11
    row: 5
    column: 11
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L05-12
    row: 5
    column: 12
    spindles: [{position: 1}, {position: 2}, {position: 3}, {position: 4}]
  - id: L06-01
    row: 6
    column: 1
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-02
    row: 6
    column: 2
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-03
    row: 6
    column: 3
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-04
    row: 6
    column: 4
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-05
    row: 6
    column: 5
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-06
    row: 6
    column: 6
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-07
    row: 6
    column: 7
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-08
    row: 6
    column: 8
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-09
    row: 6
    column: 9
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-10
    row: 6
    column: 10
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-11
    row: 6
    column: 11
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
  - id: L06-12
    row: 6
    column: 12
    spindles:
      - {position: 1, bobbin_type: polyester-150d}
      - {position: 2, bobbin_type: polyester-150d}
      - {position: 3, bobbin_type: polyester-150d}
      - {position: 4, bobbin_type: polyester-150d}
