"""The processing options' help texts now come from kinematics.options (no SQL)."""

from django.db import migrations, models


class Migration(migrations.Migration):
    dependencies = [
        ("studies", "0003_file_sessions"),
    ]

    operations = [
        migrations.AlterField(
            model_name="session",
            name="cmc34",
            field=models.CharField(
                choices=[
                    ("auto", "Measured when the markers are present, else interpolated"),
                    ("measured", "Measured (CMC3/CMC4 markers required)"),
                    ("interpolate", "Interpolated from the neighbouring metacarpals"),
                ],
                default="auto",
                help_text="Whether CMC3 and CMC4 are measured or interpolated.",
                max_length=16,
            ),
        ),
        migrations.AlterField(
            model_name="session",
            name="lowpass_hz",
            field=models.FloatField(
                blank=True,
                help_text="Zero-lag Butterworth cutoff on the markers, in Hz; empty: no filter.",
                null=True,
            ),
        ),
        migrations.AlterField(
            model_name="session",
            name="max_gap",
            field=models.PositiveIntegerField(
                default=10, help_text="Longest gap filled, in frames; longer gaps stay missing."
            ),
        ),
        migrations.AlterField(
            model_name="session",
            name="profile",
            field=models.CharField(
                blank=True,
                help_text="Marker-set profile: a built-in name (command line: also a file).",
                max_length=200,
            ),
        ),
        migrations.AlterField(
            model_name="session",
            name="side",
            field=models.CharField(
                choices=[
                    ("auto", "Detect from the markers"),
                    ("right", "Right hand"),
                    ("left", "Left hand"),
                ],
                default="auto",
                help_text="Which hand the markers are on.",
                max_length=8,
            ),
        ),
    ]
