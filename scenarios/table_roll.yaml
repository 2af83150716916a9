# A fin command from a table (table_roll.csv: t_s and a value column in degrees), linearly
# interpolated, on all four fins through the roll channel; ideal configuration.
name: table_roll
description: Roll command from a CSV table, ideal configuration.
preset: paper
config: ideal
duration: {value: 6, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
inputs:
  - channel: roll
    signal: table
    file: table_roll.csv
    column: u_deg
    unit: deg
    interpolation: linear
